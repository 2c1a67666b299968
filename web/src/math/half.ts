// IEEE 754 half-precision values, as the body file and the ONNX weights store them.

/** IEEE 754 half to number: subnormals, infinities and NaN included. */
export function halfToFloat(h: number): number {
  const s = h & 0x8000 ? -1 : 1;
  const e = (h >> 10) & 0x1f;
  const f = h & 0x3ff;
  if (e === 0) return s * f * 2 ** -24;
  if (e === 31) return f ? NaN : s * Infinity;
  return s * (1 + f / 1024) * 2 ** (e - 15);
}

let table: Float32Array | null = null;

/**
 * `count` little-endian halves from `bytes` at `offset`, as floats: through a table of all 65,536,
 * built on first use (the flows' weights alone are a million halves).
 */
export function halvesToFloats(bytes: Uint8Array, offset: number, count: number, out: Float32Array = new Float32Array(count)): Float32Array {
  if (table === null) {
    table = new Float32Array(65536);
    for (let h = 0; h < 65536; h++) table[h] = halfToFloat(h);
  }
  for (let i = 0, p = offset; i < count; i++, p += 2) out[i] = table[bytes[p] | (bytes[p + 1] << 8)];
  return out;
}
