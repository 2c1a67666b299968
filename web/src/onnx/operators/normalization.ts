// LayerNormalization, Softmax and ReduceSum: reductions along axes, in double.
import { isFloat, size } from '../tensor.js';
import { indexMap } from './broadcast.js';
import { attrFloat, attrInt, attrInts, axis, type Builder, ints, need, shapeText } from './kernel.js';

export const LayerNormalization: Builder = (ctx) => {
  const a = attrInt(ctx, 'axis', -1);
  const epsilon = attrFloat(ctx, 'epsilon', 1e-5);
  if (ctx.node.outputs.slice(1).some((o) => o !== '')) throw ctx.fail('the Mean and InvStdDev outputs are not supported');
  return (inputs, out) => {
    const x = need(inputs, 0, ctx);
    const scale = need(inputs, 1, ctx);
    const bias = inputs[2];
    if (!isFloat(x) || !isFloat(scale) || (bias && !isFloat(bias))) throw ctx.fail('expected float inputs');
    const k = axis(a, x.dims.length, ctx);
    const inner = size(x.dims.slice(k));
    const outer = size(x.dims.slice(0, k));
    const fits = (n: number): boolean => n === inner || n === 1;
    if (!fits(scale.data.length) || (bias && !fits(bias.data.length))) {
      throw ctx.fail(`scale ${shapeText(scale.dims)}${bias ? ` or bias ${shapeText(bias.dims)}` : ''} for normalized shape ${shapeText(x.dims.slice(k))}`);
    }
    const y = out.alloc('float32', x.dims);
    const s = scale.data;
    const sStep = s.length === 1 ? 0 : 1;
    const bStep = bias && bias.data.length > 1 ? 1 : 0;
    for (let o = 0; o < outer; o++) {
      const base = o * inner;
      let mean = 0;
      for (let i = 0; i < inner; i++) mean += x.data[base + i];
      mean /= inner;
      let variance = 0;
      for (let i = 0; i < inner; i++) {
        const d = x.data[base + i] - mean;
        variance += d * d;
      }
      const inv = 1 / Math.sqrt(variance / inner + epsilon);
      for (let i = 0; i < inner; i++) {
        const v = (x.data[base + i] - mean) * inv * s[i * sStep];
        y.data[base + i] = bias ? v + bias.data[i * bStep] : v;
      }
    }
    return [y];
  };
};

export const Softmax: Builder = (ctx) => {
  const a = attrInt(ctx, 'axis', -1);
  return (inputs, out) => {
    const x = need(inputs, 0, ctx);
    if (!isFloat(x)) throw ctx.fail(`input of type ${x.type}, expected float`);
    const k = axis(a, x.dims.length, ctx);
    const len = x.dims[k];
    const inner = size(x.dims.slice(k + 1));
    const outer = size(x.dims.slice(0, k));
    const y = out.alloc('float32', x.dims);
    for (let o = 0; o < outer; o++) {
      for (let j = 0; j < inner; j++) {
        const base = o * len * inner + j;
        let max = -Infinity;
        for (let i = 0; i < len; i++) max = Math.max(max, x.data[base + i * inner]);
        let sum = 0;
        for (let i = 0; i < len; i++) sum += Math.exp(x.data[base + i * inner] - max);
        for (let i = 0; i < len; i++) y.data[base + i * inner] = Math.exp(x.data[base + i * inner] - max) / sum;
      }
    }
    return [y];
  };
};

export const ReduceSum: Builder = (ctx) => {
  const keepDims = attrInt(ctx, 'keepdims', 1) !== 0;
  const noopWithEmptyAxes = attrInt(ctx, 'noop_with_empty_axes', 0) !== 0;
  // Before opset 13 the axes were an attribute.
  const fixed = attrInts(ctx, 'axes');
  return (inputs, out) => {
    const x = need(inputs, 0, ctx);
    const given = fixed ?? (inputs[1] ? ints(inputs[1], ctx, 'axes') : []);
    if (given.length === 0 && noopWithEmptyAxes) return [x];
    const rank = x.dims.length;
    const axes = new Set(given.length === 0 ? x.dims.map((_, i) => i) : given.map((g) => axis(g, rank, ctx)));
    const kept = x.dims.map((d, i) => (axes.has(i) ? 1 : d));
    const dims = keepDims ? kept : x.dims.filter((_, i) => !axes.has(i));
    const y = out.alloc(x.type === 'int64' ? 'int64' : 'float32', dims);
    const sums = new Float64Array(y.data.length);
    const map = indexMap(kept, x.dims);
    for (let i = 0; i < map.length; i++) sums[map[i]] += x.data[i];
    y.data.set(sums);
    return [y];
  };
};

export const NORMALIZATION: Record<string, Builder> = { LayerNormalization, Softmax, ReduceSum };
