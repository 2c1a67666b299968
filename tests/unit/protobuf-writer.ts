// A protobuf writer just big enough to build small ONNX models by hand in tests.
export const varint = (v: number): number[] => {
  const out: number[] = [];
  do {
    let b = v & 0x7f;
    v = Math.floor(v / 128);
    if (v > 0) b |= 0x80;
    out.push(b);
  } while (v > 0);
  return out;
};
/** A length-delimited field. */
export const bytesField = (field: number, payload: number[]): number[] => [...varint((field << 3) | 2), ...varint(payload.length), ...payload];
export const str = (field: number, s: string): number[] => bytesField(field, [...new TextEncoder().encode(s)]);
export const intField = (field: number, v: number): number[] => [...varint(field << 3), ...varint(v)];
