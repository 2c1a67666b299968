// Gemm, MatMul and Conv. Row-major loops with the contiguous output dimension innermost; a constant
// weight is laid out [K, N] once at load so every product reads it that way. Sums run in double.
import { isFloat, size, type Tensor } from '../tensor.js';
import { broadcastDims, mapper } from './broadcast.js';
import { attr, attrFloat, attrInt, attrInts, attrString, type BuildContext, type Builder, need, shapeText } from './kernel.js';

/** out[m, :] += a[m, :] @ w for an [M, K] `a` (row stride `lda`) and a [K, N] `w`, accumulated in `acc`. */
function product(a: Float32Array, aOffset: number, w: Float32Array, wOffset: number, m: number, k: number, n: number, out: Float32Array, outOffset: number, acc: Float64Array, alpha: number, init: (row: number, acc: Float64Array) => void): void {
  for (let r = 0; r < m; r++) {
    init(r, acc);
    const ar = aOffset + r * k;
    for (let i = 0; i < k; i++) {
      const x = alpha * a[ar + i];
      if (x === 0) continue;
      const wr = wOffset + i * n;
      for (let j = 0; j < n; j++) acc[j] += x * w[wr + j];
    }
    const o = outOffset + r * n;
    for (let j = 0; j < n; j++) out[o + j] = acc[j];
  }
}

/** A [rows, cols] matrix transposed to [cols, rows]. */
function transpose2d(x: Float32Array, rows: number, cols: number): Float32Array {
  const y = new Float32Array(x.length);
  for (let r = 0; r < rows; r++) for (let c = 0; c < cols; c++) y[c * rows + r] = x[r * cols + c];
  return y;
}

function floatInput(inputs: readonly (Tensor | undefined)[], i: number, ctx: BuildContext): Tensor<'float32' | 'float16'> {
  const t = need(inputs, i, ctx);
  if (!isFloat(t)) throw ctx.fail(`input ${i} of type ${t.type}, expected float`);
  return t;
}

const zero = (_row: number, acc: Float64Array): void => {
  acc.fill(0);
};

export const Gemm: Builder = (ctx) => {
  const transA = attrInt(ctx, 'transA', 0) !== 0;
  const transB = attrInt(ctx, 'transB', 0) !== 0;
  const alpha = attrFloat(ctx, 'alpha', 1);
  const beta = attrFloat(ctx, 'beta', 1);
  const b0 = ctx.constant(1);
  if (b0 && b0.dims.length !== 2) throw ctx.fail(`B has shape ${shapeText(b0.dims)}, expected a matrix`);
  // The constant weight as [K, N], transposed once here rather than read across rows on every run.
  const fixedW = b0 && isFloat(b0) ? (transB ? transpose2d(b0.data as Float32Array, b0.dims[0], b0.dims[1]) : (b0.data as Float32Array)) : null;
  const map = mapper();
  let acc = new Float64Array(0);
  return (inputs, out) => {
    const a = floatInput(inputs, 0, ctx);
    const b = floatInput(inputs, 1, ctx);
    if (a.dims.length !== 2 || b.dims.length !== 2) throw ctx.fail(`A ${shapeText(a.dims)} and B ${shapeText(b.dims)} are not matrices`);
    const [m, k] = transA ? [a.dims[1], a.dims[0]] : [a.dims[0], a.dims[1]];
    const [kb, n] = transB ? [b.dims[1], b.dims[0]] : [b.dims[0], b.dims[1]];
    if (k !== kb) throw ctx.fail(`A ${shapeText(a.dims)} and B ${shapeText(b.dims)} do not multiply (transA ${Number(transA)}, transB ${Number(transB)})`);
    const w = fixedW ?? (transB ? transpose2d(b.data, b.dims[0], b.dims[1]) : b.data);
    const x = transA ? transpose2d(a.data, a.dims[0], a.dims[1]) : a.data;
    if (acc.length < n) acc = new Float64Array(n);
    const row = acc.subarray(0, n);
    const y = out.alloc('float32', [m, n]);
    const c = inputs[2];
    let init = zero;
    if (c !== undefined && beta !== 0) {
      if (!isFloat(c)) throw ctx.fail(`C of type ${c.type}, expected float`);
      const dims = broadcastDims([c.dims, [m, n]], ctx);
      if (dims.length !== 2 || dims[0] !== m || dims[1] !== n) throw ctx.fail(`C ${shapeText(c.dims)} does not broadcast to ${shapeText([m, n])}`);
      const ic = map(c.dims, [m, n]);
      const cd = c.data;
      init = (r, accRow) => {
        const base = r * n;
        for (let j = 0; j < n; j++) accRow[j] = beta * cd[ic ? ic[base + j] : base + j];
      };
    }
    product(x, 0, w, 0, m, k, n, y.data, 0, row, alpha, init);
    return [y];
  };
};

export const MatMul: Builder = (ctx) => {
  let acc = new Float64Array(0);
  return (inputs, out) => {
    const a = floatInput(inputs, 0, ctx);
    const b = floatInput(inputs, 1, ctx);
    if (a.dims.length === 0 || b.dims.length === 0) throw ctx.fail('scalar operand');
    // 1-D operands are a row (A) or a column (B), and that dimension leaves the result.
    const ad = a.dims.length === 1 ? [1, a.dims[0]] : a.dims;
    const bd = b.dims.length === 1 ? [b.dims[0], 1] : b.dims;
    const m = ad[ad.length - 2];
    const k = ad[ad.length - 1];
    const n = bd[bd.length - 1];
    if (bd[bd.length - 2] !== k) throw ctx.fail(`${shapeText(a.dims)} and ${shapeText(b.dims)} do not multiply`);
    const batch = broadcastDims([ad.slice(0, -2), bd.slice(0, -2)], ctx);
    const dims = [...batch, ...(a.dims.length === 1 ? [] : [m]), ...(b.dims.length === 1 ? [] : [n])];
    const y = out.alloc('float32', dims);
    if (acc.length < n) acc = new Float64Array(n);
    const row = acc.subarray(0, n);
    const count = size(batch);
    const aBatch = size(ad.slice(0, -2));
    const bBatch = size(bd.slice(0, -2));
    // Which A and B matrix each output matrix reads (broadcast batch dims).
    const ia = aBatch === count ? null : aBatch === 1 ? 0 : broadcastIndex(ad.slice(0, -2), batch);
    const ib = bBatch === count ? null : bBatch === 1 ? 0 : broadcastIndex(bd.slice(0, -2), batch);
    for (let p = 0; p < count; p++) {
      const pa = ia === null ? p : typeof ia === 'number' ? 0 : ia[p];
      const pb = ib === null ? p : typeof ib === 'number' ? 0 : ib[p];
      product(a.data, pa * m * k, b.data, pb * k * n, m, k, n, y.data, p * m * n, row, 1, zero);
    }
    return [y];
  };
};

const batchMap = mapper();
function broadcastIndex(inDims: readonly number[], outDims: readonly number[]): Int32Array | null {
  return batchMap(inDims, outDims);
}

/** 1-D convolution (N x C x L), as the temporal encoder's dilated ones; other ranks are refused at load. */
export const Conv: Builder = (ctx) => {
  const autoPad = attrString(ctx, 'auto_pad', 'NOTSET');
  if (autoPad !== 'NOTSET') throw ctx.fail(`auto_pad '${autoPad}' is not supported (explicit pads are)`);
  const group = attrInt(ctx, 'group', 1);
  const w0 = ctx.constant(1);
  const kernelShape = attrInts(ctx, 'kernel_shape');
  const spatial = kernelShape?.length ?? (w0 ? w0.dims.length - 2 : 1);
  if (spatial !== 1) throw ctx.fail(`${spatial}-D convolution is not supported (1-D is)`);
  const stride = attrInts(ctx, 'strides')?.[0] ?? 1;
  const dilation = attrInts(ctx, 'dilations')?.[0] ?? 1;
  const pads = attrInts(ctx, 'pads') ?? [0, 0];
  if (attr(ctx, 'pads') && pads.length !== 2) throw ctx.fail(`pads [${pads.join(', ')}] for a 1-D convolution`);
  const [padBefore, padAfter] = pads;
  return (inputs, out) => {
    const x = floatInput(inputs, 0, ctx);
    const w = floatInput(inputs, 1, ctx);
    if (x.dims.length !== 3 || w.dims.length !== 3) throw ctx.fail(`X ${shapeText(x.dims)} and W ${shapeText(w.dims)}: expected N x C x L and M x C/group x k`);
    const [batch, channels, length] = x.dims;
    const [filters, perGroup, kernel] = w.dims;
    if (channels !== perGroup * group || filters % group !== 0) throw ctx.fail(`X ${shapeText(x.dims)}, W ${shapeText(w.dims)} and group ${group} do not fit`);
    const bias = inputs[2];
    if (bias !== undefined && (!isFloat(bias) || bias.data.length !== filters)) throw ctx.fail(`bias ${shapeText(bias.dims)} for ${filters} filters`);
    const outLen = Math.floor((length + padBefore + padAfter - dilation * (kernel - 1) - 1) / stride) + 1;
    if (!(outLen > 0)) throw ctx.fail(`input length ${length} is shorter than the kernel's reach`);
    const y = out.alloc('float32', [batch, filters, outLen]);
    const filtersPerGroup = filters / group;
    const acc = new Float64Array(outLen);
    for (let nb = 0; nb < batch; nb++) {
      for (let f = 0; f < filters; f++) {
        acc.fill(bias ? bias.data[f] : 0);
        const g = Math.floor(f / filtersPerGroup);
        for (let c = 0; c < perGroup; c++) {
          const xBase = (nb * channels + g * perGroup + c) * length;
          const wBase = (f * perGroup + c) * kernel;
          for (let t = 0; t < kernel; t++) {
            const wv = w.data[wBase + t];
            const shift = t * dilation - padBefore;
            // Output positions whose tap lands inside the input.
            const lo = Math.max(0, Math.ceil(-shift / stride));
            const hi = Math.min(outLen, Math.floor((length - 1 - shift) / stride) + 1);
            for (let o = lo; o < hi; o++) acc[o] += wv * x.data[xBase + o * stride + shift];
          }
        }
        const yBase = (nb * filters + f) * outLen;
        for (let o = 0; o < outLen; o++) y.data[yBase + o] = acc[o];
      }
    }
    return [y];
  };
};

export const LINALG: Record<string, Builder> = { Gemm, MatMul, Conv };
