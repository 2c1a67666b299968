// Numpy broadcasting: the output shape of several inputs, and for each input the flat index it reads
// at each output position (cached per shape pair: a batch size repeats from run to run).
import type { BuildContext } from './kernel.js';
import { shapeText } from './kernel.js';

export function broadcastDims(shapes: readonly (readonly number[])[], ctx: BuildContext): number[] {
  const rank = Math.max(...shapes.map((s) => s.length));
  const out = new Array<number>(rank).fill(1);
  for (const s of shapes) {
    for (let i = 0; i < s.length; i++) {
      const o = rank - s.length + i;
      const d = s[i];
      if (d === out[o] || d === 1) continue;
      if (out[o] !== 1) throw ctx.fail(`shapes ${shapes.map(shapeText).join(' and ')} do not broadcast`);
      out[o] = d;
    }
  }
  return out;
}

const sameDims = (a: readonly number[], b: readonly number[]): boolean => a.length === b.length && a.every((d, i) => d === b[i]);

/** For each flat position of `outDims`, the flat position of `inDims` that broadcasts to it. */
export function indexMap(inDims: readonly number[], outDims: readonly number[]): Int32Array {
  const rank = outDims.length;
  const strides = new Array<number>(rank).fill(0);
  let s = 1;
  for (let i = inDims.length - 1; i >= 0; i--) {
    const o = rank - inDims.length + i;
    strides[o] = inDims[i] === 1 ? 0 : s;
    s *= inDims[i];
  }
  let total = 1;
  for (const d of outDims) total *= d;
  const map = new Int32Array(total);
  const counter = new Array<number>(rank).fill(0);
  let offset = 0;
  for (let i = 0; i < total; i++) {
    map[i] = offset;
    for (let k = rank - 1; k >= 0; k--) {
      counter[k]++;
      offset += strides[k];
      if (counter[k] < outDims[k]) break;
      offset -= strides[k] * outDims[k];
      counter[k] = 0;
    }
  }
  return map;
}

/** indexMap() cached by shape pair; null where the input already has the output's shape. */
export function mapper(): (inDims: readonly number[], outDims: readonly number[]) => Int32Array | null {
  const cache = new Map<string, Int32Array>();
  return (inDims, outDims) => {
    if (sameDims(inDims, outDims)) return null;
    const key = `${inDims.join(',')}>${outDims.join(',')}`;
    let m = cache.get(key);
    if (!m) {
      if (cache.size >= 32) cache.clear();
      m = indexMap(inDims, outDims);
      cache.set(key, m);
    }
    return m;
  };
}
