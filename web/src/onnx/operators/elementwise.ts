// Elementwise operators: unary maths, Cast, and the broadcasting binary and Where ones.
import { type DType, isFloat, type Tensor } from '../tensor.js';
import { broadcastDims, mapper } from './broadcast.js';
import { erf } from './erf.js';
import { attrInt, type BuildContext, type Builder, type Kernel, need } from './kernel.js';

type Unary = (x: number) => number;

function unary(f: Unary): Builder {
  return (ctx) => (inputs, out) => {
    const x = need(inputs, 0, ctx);
    if (!isFloat(x)) throw ctx.fail(`expected a float input, got ${x.type}`);
    const y = out.alloc('float32', x.dims);
    const src = x.data;
    const dst = y.data;
    for (let i = 0; i < src.length; i++) dst[i] = f(src[i]);
    return [y];
  };
}

export const UNARY: Record<string, Builder> = {
  Sigmoid: unary((x) => (x >= 0 ? 1 / (1 + Math.exp(-x)) : Math.exp(x) / (1 + Math.exp(x)))),
  Tanh: unary(Math.tanh),
  Neg: unary((x) => -x),
  Exp: unary(Math.exp),
  Log: unary(Math.log),
  Relu: unary((x) => (x > 0 ? x : 0)),
  Erf: unary(erf),
};

// TensorProto.DataType codes Cast can produce.
const CAST_TARGETS: Record<number, DType> = { 1: 'float32', 7: 'int64', 9: 'bool' };

export const Cast: Builder = (ctx) => {
  const to = attrInt(ctx, 'to', 0);
  const type = CAST_TARGETS[to];
  if (type === undefined) throw ctx.fail(`cast to data type ${to} is not supported (float32, int64 and bool are)`);
  return (inputs, out) => {
    const x = need(inputs, 0, ctx);
    if (x.type === type) return [x];
    const y = out.alloc(type, x.dims);
    const src = x.data;
    const dst = y.data;
    if (type === 'int64' && isFloat(x)) for (let i = 0; i < src.length; i++) dst[i] = Math.trunc(src[i]);
    else if (type === 'bool') for (let i = 0; i < src.length; i++) dst[i] = src[i] !== 0 ? 1 : 0;
    else for (let i = 0; i < src.length; i++) dst[i] = src[i];
    return [y];
  };
};

type Binary = (a: number, b: number) => number;

/** `result`: 'same' keeps the inputs' type (float16 computes as float32), 'bool' for comparisons. */
function binary(f: Binary, result: 'same' | 'bool', intF: Binary = f, accepts?: (t: Tensor) => boolean): Builder {
  return (ctx) => {
    const mapA = mapper();
    const mapB = mapper();
    return (inputs, out) => {
      const a = need(inputs, 0, ctx);
      const b = need(inputs, 1, ctx);
      const floats = isFloat(a) && isFloat(b);
      if (!floats && a.type !== b.type) throw ctx.fail(`inputs of types ${a.type} and ${b.type}`);
      if (accepts && !(accepts(a) && accepts(b))) throw ctx.fail(`unsupported input type ${a.type}`);
      const type: DType = result === 'bool' ? 'bool' : floats ? 'float32' : a.type;
      const g = a.type === 'int64' ? intF : f;
      const dims = a.dims.length === b.dims.length && a.dims.every((d, i) => d === b.dims[i]) ? a.dims : broadcastDims([a.dims, b.dims], ctx);
      const y = out.alloc(type, dims);
      const dst = y.data;
      const x0 = a.data;
      const x1 = b.data;
      const n = dst.length;
      if (x1.length === 1) {
        const v = x1[0];
        if (x0.length === n) for (let i = 0; i < n; i++) dst[i] = g(x0[i], v);
        else for (let i = 0; i < n; i++) dst[i] = g(x0[0], v);
      } else if (x0.length === 1) {
        const v = x0[0];
        if (x1.length === n) for (let i = 0; i < n; i++) dst[i] = g(v, x1[i]);
        else for (let i = 0; i < n; i++) dst[i] = g(v, x1[0]);
      } else {
        const ia = mapA(a.dims, dims);
        const ib = mapB(b.dims, dims);
        if (ia === null && ib === null) for (let i = 0; i < n; i++) dst[i] = g(x0[i], x1[i]);
        else if (ia === null && ib !== null) for (let i = 0; i < n; i++) dst[i] = g(x0[i], x1[ib[i]]);
        else if (ia !== null && ib === null) for (let i = 0; i < n; i++) dst[i] = g(x0[ia[i]], x1[i]);
        else if (ia !== null && ib !== null) for (let i = 0; i < n; i++) dst[i] = g(x0[ia[i]], x1[ib[i]]);
      }
      return [y];
    };
  };
}

const isBool = (t: Tensor): boolean => t.type === 'bool';

export const BINARY: Record<string, Builder> = {
  Add: binary((a, b) => a + b, 'same'),
  Sub: binary((a, b) => a - b, 'same'),
  Mul: binary((a, b) => a * b, 'same'),
  // Integer division truncates toward zero, as onnxruntime's does.
  Div: binary((a, b) => a / b, 'same', (a, b) => Math.trunc(a / b)),
  Greater: binary((a, b) => (a > b ? 1 : 0), 'bool'),
  Equal: binary((a, b) => (a === b ? 1 : 0), 'bool'),
  And: binary((a, b) => (a !== 0 && b !== 0 ? 1 : 0), 'bool', undefined, isBool),
};

export const Where: Builder = (ctx: BuildContext): Kernel => {
  const maps = [mapper(), mapper(), mapper()];
  return (inputs, out) => {
    const c = need(inputs, 0, ctx);
    const x = need(inputs, 1, ctx);
    const y = need(inputs, 2, ctx);
    if (c.type !== 'bool') throw ctx.fail(`condition of type ${c.type}, expected bool`);
    const floats = isFloat(x) && isFloat(y);
    if (!floats && x.type !== y.type) throw ctx.fail(`inputs of types ${x.type} and ${y.type}`);
    const dims = broadcastDims([c.dims, x.dims, y.dims], ctx);
    const r = out.alloc(floats ? 'float32' : x.type, dims);
    const [ic, ix, iy] = [maps[0](c.dims, dims), maps[1](x.dims, dims), maps[2](y.dims, dims)];
    const dst = r.data;
    for (let i = 0; i < dst.length; i++) {
      dst[i] = c.data[ic ? ic[i] : i] ? x.data[ix ? ix[i] : i] : y.data[iy ? iy[i] : i];
    }
    return [r];
  };
};

