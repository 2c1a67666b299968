// Operators that move values without computing new ones: shapes, views, copies and padding.
import { allocate, type DType, size, type Tensor, tensor } from '../tensor.js';
import { broadcastDims, mapper } from './broadcast.js';
import { attr, attrInt, attrInts, attrString, axis, type BuildContext, type Builder, ints, need, rowStrides, shapeText } from './kernel.js';

/** The same data under other dims: no copy (a node never writes its inputs). */
const view = (t: Tensor, dims: readonly number[]): Tensor => tensor(t.type, dims, t.data);

export const Identity: Builder = (ctx) => (inputs) => [need(inputs, 0, ctx)];

export const Constant: Builder = (ctx) => {
  const a = attr(ctx, 'value') ?? attr(ctx, 'value_float') ?? attr(ctx, 'value_floats') ?? attr(ctx, 'value_int') ?? attr(ctx, 'value_ints');
  let value: Tensor;
  if (a?.kind === 'tensor') value = a.value;
  else if (a?.kind === 'float') value = tensor('float32', [], Float32Array.of(a.value));
  else if (a?.kind === 'floats') value = tensor('float32', [a.value.length], Float32Array.from(a.value));
  else if (a?.kind === 'int') value = tensor('int64', [], Float64Array.of(a.value));
  else if (a?.kind === 'ints') value = tensor('int64', [a.value.length], Float64Array.from(a.value));
  else throw ctx.fail('no value attribute (value, value_float(s) or value_int(s)) it supports');
  return () => [value];
};

export const ConstantOfShape: Builder = (ctx) => {
  const a = attr(ctx, 'value');
  if (a !== undefined && (a.kind !== 'tensor' || a.value.data.length !== 1)) throw ctx.fail("attribute 'value' is not a one-element tensor");
  const type: DType = a?.kind === 'tensor' ? a.value.type : 'float32';
  const fill = a?.kind === 'tensor' ? a.value.data[0] : 0;
  return (inputs, out) => {
    const dims = ints(need(inputs, 0, ctx), ctx, 'shape');
    const y = out.alloc(type === 'float16' ? 'float32' : type, dims);
    y.data.fill(fill);
    return [y];
  };
};

export const Shape: Builder = (ctx) => {
  const start = attrInt(ctx, 'start', 0);
  const end = attr(ctx, 'end') === undefined ? null : attrInt(ctx, 'end', 0);
  return (inputs) => {
    const dims = need(inputs, 0, ctx).dims;
    const r = dims.length;
    const clamp = (v: number): number => Math.min(r, Math.max(0, v < 0 ? v + r : v));
    const picked = dims.slice(clamp(start), end === null ? r : clamp(end));
    return [tensor('int64', [picked.length], Float64Array.from(picked))];
  };
};

export const Reshape: Builder = (ctx) => {
  const allowZero = attrInt(ctx, 'allowzero', 0) !== 0;
  return (inputs) => {
    const x = need(inputs, 0, ctx);
    const want = ints(need(inputs, 1, ctx), ctx, 'shape');
    const dims = want.map((d, i) => (d === 0 && !allowZero ? (x.dims[i] ?? 0) : d));
    const free = dims.indexOf(-1);
    if (free >= 0) {
      const known = dims.reduce((p, d, i) => (i === free ? p : p * d), 1);
      dims[free] = known === 0 ? 0 : x.data.length / known;
    }
    if (dims.some((d) => !Number.isInteger(d) || d < 0) || size(dims) !== x.data.length) {
      throw ctx.fail(`cannot reshape ${shapeText(x.dims)} to ${shapeText(want)}`);
    }
    return [view(x, dims)];
  };
};

export const Flatten: Builder = (ctx) => {
  const a = attrInt(ctx, 'axis', 1);
  return (inputs) => {
    const x = need(inputs, 0, ctx);
    const k = a < 0 ? a + x.dims.length : a;
    if (!(k >= 0 && k <= x.dims.length)) throw ctx.fail(`axis ${a} out of range for rank ${x.dims.length}`);
    return [view(x, [size(x.dims.slice(0, k)), size(x.dims.slice(k))])];
  };
};

export const Unsqueeze: Builder = (ctx) => {
  const fixed = attrInts(ctx, 'axes');
  return (inputs) => {
    const x = need(inputs, 0, ctx);
    const axes = fixed ?? ints(need(inputs, 1, ctx), ctx, 'axes');
    const rank = x.dims.length + axes.length;
    const at = new Set(axes.map((a) => axis(a, rank, ctx)));
    if (at.size !== axes.length) throw ctx.fail(`repeated axes [${axes.join(', ')}]`);
    const dims: number[] = [];
    let k = 0;
    for (let i = 0; i < rank; i++) dims.push(at.has(i) ? 1 : x.dims[k++]);
    return [view(x, dims)];
  };
};

export const Concat: Builder = (ctx) => {
  const a = attrInt(ctx, 'axis', 0);
  return (inputs, out) => {
    const xs = inputs.filter((t): t is Tensor => t !== undefined);
    if (xs.length === 0) throw ctx.fail('no inputs');
    const first = xs[0];
    const rank = first.dims.length;
    const k = axis(a, rank, ctx);
    for (const x of xs) {
      if (x.dims.length !== rank || x.dims.some((d, i) => i !== k && d !== first.dims[i]) || (x.type === 'bool') !== (first.type === 'bool') || (x.type === 'int64') !== (first.type === 'int64')) {
        throw ctx.fail(`cannot join ${xs.map((t) => `${t.type}${shapeText(t.dims)}`).join(', ')} on axis ${k}`);
      }
    }
    const dims = first.dims.slice();
    dims[k] = xs.reduce((s, x) => s + x.dims[k], 0);
    const y = out.alloc(first.type === 'float16' ? 'float32' : first.type, dims);
    const outer = size(dims.slice(0, k));
    const inner = size(dims.slice(k + 1));
    const row = dims[k] * inner;
    let offset = 0;
    for (const x of xs) {
      const chunk = x.dims[k] * inner;
      for (let o = 0; o < outer; o++) y.data.set(x.data.subarray(o * chunk, (o + 1) * chunk), o * row + offset);
      offset += chunk;
    }
    return [y];
  };
};

/** Copies `x` read at `start + step * i` along each axis into an output of `dims`. */
function strided(x: Tensor, dims: readonly number[], start: readonly number[], step: readonly number[], out: Parameters<ReturnType<Builder>>[1]): Tensor {
  const rank = dims.length;
  const y = out.alloc(x.type === 'float16' ? 'float32' : x.type, dims);
  const n = y.data.length;
  if (n === 0) return y;
  const strides = rowStrides(x.dims);
  const counter = new Array<number>(rank).fill(0);
  let offset = 0;
  for (let i = 0; i < rank; i++) offset += start[i] * strides[i];
  const last = rank - 1;
  const innerLen = rank === 0 ? 1 : dims[last];
  const innerStep = rank === 0 ? 0 : step[last] * strides[last];
  for (let o = 0; o < n; o += innerLen) {
    let p = offset;
    for (let j = 0; j < innerLen; j++, p += innerStep) y.data[o + j] = x.data[p];
    for (let k = last - 1; k >= 0; k--) {
      counter[k]++;
      offset += step[k] * strides[k];
      if (counter[k] < dims[k]) break;
      offset -= step[k] * strides[k] * dims[k];
      counter[k] = 0;
    }
  }
  return y;
}

export const Slice: Builder = (ctx) => (inputs, out) => {
  const x = need(inputs, 0, ctx);
  const rank = x.dims.length;
  const starts = ints(need(inputs, 1, ctx), ctx, 'starts');
  const ends = ints(need(inputs, 2, ctx), ctx, 'ends');
  const axes = inputs[3] ? ints(inputs[3], ctx, 'axes') : starts.map((_, i) => i);
  const steps = inputs[4] ? ints(inputs[4], ctx, 'steps') : starts.map(() => 1);
  if (ends.length !== starts.length || axes.length !== starts.length || steps.length !== starts.length) throw ctx.fail('starts, ends, axes and steps differ in length');
  const start = new Array<number>(rank).fill(0);
  const step = new Array<number>(rank).fill(1);
  const dims = x.dims.slice();
  for (let i = 0; i < starts.length; i++) {
    const k = axis(axes[i], rank, ctx);
    const d = x.dims[k];
    const st = steps[i];
    if (st === 0) throw ctx.fail('step 0');
    let b = starts[i] < 0 ? starts[i] + d : starts[i];
    let e = ends[i] < 0 ? ends[i] + d : ends[i];
    if (st > 0) {
      b = Math.min(Math.max(b, 0), d);
      e = Math.min(Math.max(e, 0), d);
    } else {
      b = Math.min(Math.max(b, 0), d - 1);
      e = Math.min(Math.max(e, -1), d - 1);
    }
    start[k] = b;
    step[k] = st;
    dims[k] = Math.max(0, Math.ceil((e - b) / st));
  }
  return [strided(x, dims, start, step, out)];
};

export const Transpose: Builder = (ctx) => {
  const fixed = attrInts(ctx, 'perm');
  return (inputs, out) => {
    const x = need(inputs, 0, ctx);
    const rank = x.dims.length;
    const perm = fixed ?? x.dims.map((_, i) => rank - 1 - i);
    if (perm.length !== rank || new Set(perm).size !== rank || perm.some((p) => p < 0 || p >= rank)) throw ctx.fail(`perm [${perm.join(', ')}] for rank ${rank}`);
    const strides = rowStrides(x.dims);
    const dims = perm.map((p) => x.dims[p]);
    const y = out.alloc(x.type === 'float16' ? 'float32' : x.type, dims);
    const n = y.data.length;
    const step = perm.map((p) => strides[p]);
    const counter = new Array<number>(rank).fill(0);
    let offset = 0;
    for (let o = 0; o < n; o++) {
      y.data[o] = x.data[offset];
      for (let k = rank - 1; k >= 0; k--) {
        counter[k]++;
        offset += step[k];
        if (counter[k] < dims[k]) break;
        offset -= step[k] * dims[k];
        counter[k] = 0;
      }
    }
    return [y];
  };
};

export const Gather: Builder = (ctx) => {
  const a = attrInt(ctx, 'axis', 0);
  return (inputs, out) => {
    const x = need(inputs, 0, ctx);
    const idx = need(inputs, 1, ctx);
    const indices = ints(idx, ctx, 'indices');
    const k = axis(a, x.dims.length, ctx);
    const d = x.dims[k];
    const dims = [...x.dims.slice(0, k), ...idx.dims, ...x.dims.slice(k + 1)];
    const y = out.alloc(x.type === 'float16' ? 'float32' : x.type, dims);
    const outer = size(x.dims.slice(0, k));
    const inner = size(x.dims.slice(k + 1));
    let o = 0;
    for (let b = 0; b < outer; b++) {
      for (const raw of indices) {
        const i = raw < 0 ? raw + d : raw;
        if (!(i >= 0 && i < d)) throw ctx.fail(`index ${raw} out of range for axis ${k} of size ${d}`);
        const from = (b * d + i) * inner;
        if (inner === 1) y.data[o++] = x.data[from];
        else {
          y.data.set(x.data.subarray(from, from + inner), o);
          o += inner;
        }
      }
    }
    return [y];
  };
};

export const Expand: Builder = (ctx) => {
  const map = mapper();
  return (inputs, out) => {
    const x = need(inputs, 0, ctx);
    const dims = broadcastDims([x.dims, ints(need(inputs, 1, ctx), ctx, 'shape')], ctx);
    const m = map(x.dims, dims);
    if (m === null) return [x];
    const y = out.alloc(x.type === 'float16' ? 'float32' : x.type, dims);
    for (let i = 0; i < m.length; i++) y.data[i] = x.data[m[i]];
    return [y];
  };
};

export const Pad: Builder = (ctx) => {
  const mode = attrString(ctx, 'mode', 'constant');
  if (mode !== 'constant') throw ctx.fail(`mode '${mode}' is not supported (constant is)`);
  return (inputs, out) => {
    const x = need(inputs, 0, ctx);
    const rank = x.dims.length;
    const pads = ints(need(inputs, 1, ctx), ctx, 'pads');
    const value = inputs[2] && inputs[2].data.length > 0 ? inputs[2].data[0] : 0;
    const axes = inputs[3] ? ints(inputs[3], ctx, 'axes').map((a) => axis(a, rank, ctx)) : x.dims.map((_, i) => i);
    if (pads.length !== 2 * axes.length) throw ctx.fail(`${pads.length} pads for ${axes.length} axes`);
    const before = new Array<number>(rank).fill(0);
    const after = new Array<number>(rank).fill(0);
    axes.forEach((k, i) => {
      before[k] = pads[i];
      after[k] = pads[i + axes.length];
    });
    const dims = x.dims.map((d, i) => d + before[i] + after[i]);
    if (dims.some((d) => d < 0)) throw ctx.fail(`pads [${pads.join(', ')}] crop ${shapeText(x.dims)} below nothing`);
    const y = out.alloc(x.type === 'float16' ? 'float32' : x.type, dims);
    y.data.fill(value);
    const n = y.data.length;
    const inStrides = rowStrides(x.dims);
    const counter = new Array<number>(rank).fill(0);
    for (let o = 0; o < n; o++) {
      let p = 0;
      let inside = true;
      for (let k = 0; k < rank; k++) {
        const c = counter[k] - before[k];
        if (c < 0 || c >= x.dims[k]) {
          inside = false;
          break;
        }
        p += c * inStrides[k];
      }
      if (inside) y.data[o] = x.data[p];
      for (let k = rank - 1; k >= 0; k--) {
        if (++counter[k] < dims[k]) break;
        counter[k] = 0;
      }
    }
    return [y];
  };
};

export const SHAPE: Record<string, Builder> = { Identity, Constant, ConstantOfShape, Shape, Reshape, Flatten, Unsqueeze, Concat, Slice, Transpose, Gather, Expand, Pad };

export type { BuildContext };
