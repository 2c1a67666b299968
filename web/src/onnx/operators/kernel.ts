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

export function attrInt(ctx: BuildContext, name: string, fallback: number): number {
  const a = attr(ctx, name);
  if (a === undefined) return fallback;
  if (a.kind !== 'int') throw ctx.fail(`attribute '${name}' is not an int`);
  return a.value;
}

export function attrFloat(ctx: BuildContext, name: string, fallback: number): number {
  const a = attr(ctx, name);
  if (a === undefined) return fallback;
  if (a.kind !== 'float') throw ctx.fail(`attribute '${name}' is not a float`);
  return a.value;
}

export function attrInts(ctx: BuildContext, name: string): readonly number[] | undefined {
  const a = attr(ctx, name);
  if (a === undefined) return undefined;
  if (a.kind !== 'ints') throw ctx.fail(`attribute '${name}' is not a list of ints`);
  return a.value;
}

export function attrString(ctx: BuildContext, name: string, fallback: string): string {
  const a = attr(ctx, name);
  if (a === undefined) return fallback;
  if (a.kind !== 'string') throw ctx.fail(`attribute '${name}' is not a string`);
  return a.value;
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
