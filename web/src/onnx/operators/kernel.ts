// What an operator is to the session: built once at load from its node (attributes read, constant
// inputs prepared), then called on every run.
import type { FlagModelError } from '../../errors/index.js';
import type { Attribute, NodeDef } from '../model.js';
import type { DType, Tensor, TensorData } from '../tensor.js';

/** Output buffers of one node, kept from one run to the next while their size stays the same. */
export interface Outputs {
  alloc<T extends DType>(type: T, dims: readonly number[], index?: number): Tensor<T>;
}

export type Kernel = (inputs: readonly (Tensor | undefined)[], out: Outputs) => Tensor[];

export interface BuildContext {
  readonly node: NodeDef;
  readonly opset: number;
  /** The value of input `i` where load time knows it (an initializer or a folded constant). */
  constant(i: number): Tensor | undefined;
  /** An error naming the file, the node and its operator. */
  fail(message: string): FlagModelError;
}

export type Builder = (ctx: BuildContext) => Kernel;

export function attr(ctx: BuildContext, name: string): Attribute | undefined {
  return ctx.node.attributes.get(name);
}

type AttrValues = { [A in Attribute as A['kind']]: A['value'] };
type AttrValue<K extends Attribute['kind']> = AttrValues[K];

/** Attribute `name` when it is of `kind`; undefined when absent; an error naming `what` it should be. */
function typedAttr<K extends Attribute['kind']>(ctx: BuildContext, name: string, kind: K, what: string): AttrValue<K> | undefined {
  const a = attr(ctx, name);
  if (a === undefined) return undefined;
  if (a.kind !== kind) throw ctx.fail(`attribute '${name}' is not ${what}`);
  return (a as { readonly value: unknown }).value as AttrValue<K>;
}

export const attrInt = (ctx: BuildContext, name: string, fallback: number): number => typedAttr(ctx, name, 'int', 'an int') ?? fallback;

export const attrFloat = (ctx: BuildContext, name: string, fallback: number): number => typedAttr(ctx, name, 'float', 'a float') ?? fallback;

export const attrInts = (ctx: BuildContext, name: string): readonly number[] | undefined => typedAttr(ctx, name, 'ints', 'a list of ints');

export const attrString = (ctx: BuildContext, name: string, fallback: string): string => typedAttr(ctx, name, 'string', 'a string') ?? fallback;

/** Row-major strides of `dims`: how far one step along each axis moves in the flat data. */
export function rowStrides(dims: readonly number[]): number[] {
  const strides = new Array<number>(dims.length);
  let s = 1;
  for (let i = dims.length - 1; i >= 0; i--) {
    strides[i] = s;
    s *= dims[i];
  }
  return strides;
}

/** Input `i`, which the operator cannot do without. */
export function need(inputs: readonly (Tensor | undefined)[], i: number, ctx: BuildContext): Tensor {
  const t = inputs[i];
  if (t === undefined) throw ctx.fail(`input ${i} is missing`);
  return t;
}

/** An int64 input's values (shapes, axes, indices) as plain numbers. */
export function ints(t: Tensor, ctx: BuildContext, what: string): number[] {
  if (t.type !== 'int64') throw ctx.fail(`${what}: expected int64, got ${t.type}`);
  return Array.from(t.data as TensorData<'int64'>);
}

/** A possibly negative axis of a rank-`rank` tensor, checked. */
export function axis(a: number, rank: number, ctx: BuildContext): number {
  const r = a < 0 ? a + rank : a;
  if (!(r >= 0 && r < rank)) throw ctx.fail(`axis ${a} out of range for rank ${rank}`);
  return r;
}

export const shapeText = (dims: readonly number[]): string => `[${dims.join(', ')}]`;
