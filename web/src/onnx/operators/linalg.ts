// Gemm, MatMul and Conv, all as one product: out[i, j] = sum_p a[i, p] * bt[j, p] with both operands
// row-major and p (contiguous in both) innermost, four output columns at a time so the sums stay in
// registers. A constant weight is laid out [N, K] once at load; Conv's input is unrolled to columns.
import { isFloat, size, type Tensor } from '../tensor.js';
import { broadcastDims, mapper } from './broadcast.js';
import { attr, attrFloat, attrInt, attrInts, attrString, type BuildContext, type Builder, need, shapeText } from './kernel.js';

/** out[i, j] = alpha * a[i, :] . bt[j, :] for an [M, K] `a` and an [N, K] `bt`. */
function productNT(a: Float32Array, ao: number, m: number, k: number, bt: Float32Array, bo: number, n: number, out: Float32Array, oo: number, alpha: number): void {
  for (let i = 0; i < m; i++) {
    const ar = ao + i * k;
    const orow = oo + i * n;
    let j = 0;
    for (; j + 3 < n; j += 4) {
      const b0 = bo + j * k;
      const b1 = b0 + k;
      const b2 = b1 + k;
      const b3 = b2 + k;
      let s0 = 0;
      let s1 = 0;
      let s2 = 0;
      let s3 = 0;
      for (let p = 0; p < k; p++) {
        const x = a[ar + p];
        s0 += x * bt[b0 + p];
        s1 += x * bt[b1 + p];
        s2 += x * bt[b2 + p];
        s3 += x * bt[b3 + p];
      }
      out[orow + j] = alpha * s0;
      out[orow + j + 1] = alpha * s1;
      out[orow + j + 2] = alpha * s2;
      out[orow + j + 3] = alpha * s3;
    }
    for (; j < n; j++) {
      const b0 = bo + j * k;
      let s0 = 0;
      for (let p = 0; p < k; p++) s0 += a[ar + p] * bt[b0 + p];
      out[orow + j] = alpha * s0;
    }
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

export const Gemm: Builder = (ctx) => {
  const transA = attrInt(ctx, 'transA', 0) !== 0;
  const transB = attrInt(ctx, 'transB', 0) !== 0;
  const alpha = attrFloat(ctx, 'alpha', 1);
  const beta = attrFloat(ctx, 'beta', 1);
  const b0 = ctx.constant(1);
  if (b0 && b0.dims.length !== 2) throw ctx.fail(`B has shape ${shapeText(b0.dims)}, expected a matrix`);
  // The constant weight as [N, K] (transB's layout), transposed once here where it is [K, N].
  const fixedW = b0 && isFloat(b0) ? (transB ? (b0.data as Float32Array) : transpose2d(b0.data as Float32Array, b0.dims[0], b0.dims[1])) : null;
  const map = mapper();
  return (inputs, out) => {
    const a = floatInput(inputs, 0, ctx);
    const b = floatInput(inputs, 1, ctx);
    if (a.dims.length !== 2 || b.dims.length !== 2) throw ctx.fail(`A ${shapeText(a.dims)} and B ${shapeText(b.dims)} are not matrices`);
    const [m, k] = transA ? [a.dims[1], a.dims[0]] : [a.dims[0], a.dims[1]];
    const [kb, n] = transB ? [b.dims[1], b.dims[0]] : [b.dims[0], b.dims[1]];
    if (k !== kb) throw ctx.fail(`A ${shapeText(a.dims)} and B ${shapeText(b.dims)} do not multiply (transA ${Number(transA)}, transB ${Number(transB)})`);
    const w = fixedW ?? (transB ? b.data : transpose2d(b.data, b.dims[0], b.dims[1]));
    const x = transA ? transpose2d(a.data, a.dims[0], a.dims[1]) : a.data;
    const y = out.alloc('float32', [m, n]);
    productNT(x, 0, m, k, w, 0, n, y.data, 0, alpha);
    const c = inputs[2];
    if (c !== undefined && beta !== 0) {
      if (!isFloat(c)) throw ctx.fail(`C of type ${c.type}, expected float`);
      const dims = broadcastDims([c.dims, [m, n]], ctx);
      if (dims.length !== 2 || dims[0] !== m || dims[1] !== n) throw ctx.fail(`C ${shapeText(c.dims)} does not broadcast to ${shapeText([m, n])}`);
      const cd = c.data;
      const yd = y.data;
      if (cd.length === n) for (let i = 0, o = 0; i < m; i++) for (let j = 0; j < n; j++, o++) yd[o] += beta * cd[j];
      else {
        const ic = map(c.dims, [m, n]);
        for (let o = 0; o < yd.length; o++) yd[o] += beta * cd[ic ? ic[o] : o];
      }
    }
    return [y];
  };
};

export const MatMul: Builder = (ctx) => {
  // A constant 2-D B ([K, N]) as [N, K], once.
  const b0 = ctx.constant(1);
  const fixedBt = b0 && isFloat(b0) && b0.dims.length === 2 ? transpose2d(b0.data as Float32Array, b0.dims[0], b0.dims[1]) : null;
  let scratch = new Float32Array(0);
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
    const count = size(batch);
    const aBatch = size(ad.slice(0, -2));
    const bBatch = size(bd.slice(0, -2));
    // Every B matrix as [N, K]: the constant one from load, an activation's here.
    let bt: Float32Array;
    if (fixedBt && b.data === (b0 as Tensor).data) bt = fixedBt;
    else {
      if (scratch.length < b.data.length) scratch = new Float32Array(b.data.length);
      bt = scratch;
      for (let q = 0; q < bBatch; q++) {
        const base = q * k * n;
        for (let r = 0; r < k; r++) for (let c = 0; c < n; c++) bt[base + c * k + r] = b.data[base + r * n + c];
      }
    }
    // Which A and B matrix each output matrix reads (broadcast batch dims).
    const ia = aBatch === count ? null : aBatch === 1 ? null : batchMap(ad.slice(0, -2), batch);
    const ib = bBatch === count ? null : bBatch === 1 ? null : batchMap(bd.slice(0, -2), batch);
    for (let q = 0; q < count; q++) {
      const pa = aBatch === 1 ? 0 : ia ? ia[q] : q;
      const pb = bBatch === 1 ? 0 : ib ? ib[q] : q;
      productNT(a.data, pa * m * k, m, k, bt, pb * k * n, n, y.data, q * m * n, 1);
    }
    return [y];
  };
};

const batchMap = mapper();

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
  let cols = new Float32Array(0);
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
    const reach = perGroup * kernel;
    // cols[o, c * kernel + t]: the input tap filter row (c, t) reads at output position o (0 in the padding).
    if (cols.length < outLen * reach) cols = new Float32Array(outLen * reach);
    for (let nb = 0; nb < batch; nb++) {
      for (let g = 0; g < group; g++) {
        for (let o = 0; o < outLen; o++) {
          const row = o * reach;
          for (let c = 0; c < perGroup; c++) {
            const xBase = (nb * channels + g * perGroup + c) * length;
            for (let t = 0; t < kernel; t++) {
              const at = o * stride + t * dilation - padBefore;
              cols[row + c * kernel + t] = at >= 0 && at < length ? x.data[xBase + at] : 0;
            }
          }
        }
        const yBase = (nb * filters + g * filtersPerGroup) * outLen;
        productNT(w.data, g * filtersPerGroup * reach, filtersPerGroup, reach, cols, 0, outLen, y.data, yBase, 1);
        if (bias) {
          for (let f = 0; f < filtersPerGroup; f++) {
            const bv = bias.data[g * filtersPerGroup + f];
            for (let o = 0; o < outLen; o++) y.data[yBase + f * outLen + o] += bv;
          }
        }
      }
    }
    return [y];
  };
};

export const LINALG: Record<string, Builder> = { Gemm, MatMul, Conv };
