// The protobuf wire format, as much of it as ONNX files use: a message is read into its fields by
// number, and the ONNX decoder (model.ts) picks the ones it knows.
import { FlagModelError } from '../errors/index.js';

/** A field's values in file order: varints as bigint, fixed-size and length-delimited ones as bytes. */
export type Fields = Map<number, (Uint8Array | bigint)[]>;

/** One protobuf message's fields. `model` and `what` name the file and the message in errors. */
export function parseMessage(bytes: Uint8Array, model: string, what: string): Fields {
  const fields: Fields = new Map();
  let pos = 0;
  const varint = (): bigint => {
    let result = 0n;
    let shift = 0n;
    for (;;) {
      if (pos >= bytes.length) throw new FlagModelError(model, `${what}: truncated varint`);
      const b = bytes[pos++];
      result |= BigInt(b & 0x7f) << shift;
      if ((b & 0x80) === 0) return result;
      shift += 7n;
      if (shift > 63n) throw new FlagModelError(model, `${what}: varint longer than 10 bytes`);
    }
  };
  // Keys and lengths: numbers while they fit in 28 bits (all of them, in practice), BigInt beyond.
  const small = (): number => {
    let result = 0;
    for (let shift = 0; shift < 28; shift += 7) {
      if (pos >= bytes.length) throw new FlagModelError(model, `${what}: truncated varint`);
      const b = bytes[pos++];
      result |= (b & 0x7f) << shift;
      if ((b & 0x80) === 0) return result;
    }
    const start = pos - 4;
    pos = start;
    const big = varint();
    if (big > BigInt(Number.MAX_SAFE_INTEGER)) throw new FlagModelError(model, `${what}: key or length out of range`);
    return Number(big);
  };
  while (pos < bytes.length) {
    const key = small();
    const field = Math.floor(key / 8);
    const wire = key % 8;
    let value: Uint8Array | bigint;
    if (wire === 0) value = varint();
    else if (wire === 1 || wire === 5) {
      const n = wire === 1 ? 8 : 4;
      if (pos + n > bytes.length) throw new FlagModelError(model, `${what}: truncated fixed-size field ${field}`);
      value = bytes.subarray(pos, pos + n);
      pos += n;
    } else if (wire === 2) {
      const n = small();
      if (pos + n > bytes.length) throw new FlagModelError(model, `${what}: field ${field} runs past the end`);
      value = bytes.subarray(pos, pos + n);
      pos += n;
    } else throw new FlagModelError(model, `${what}: unsupported wire type ${wire} (field ${field})`);
    if (field === 0) throw new FlagModelError(model, `${what}: field number 0`);
    const list = fields.get(field);
    if (list) list.push(value);
    else fields.set(field, [value]);
  }
  return fields;
}

const decoder = new TextDecoder();

/** The length-delimited values of field `n` (sub-messages, strings, packed arrays). */
export const messages = (f: Fields, n: number): Uint8Array[] => (f.get(n) ?? []).filter((v): v is Uint8Array => v instanceof Uint8Array);

export const strings = (f: Fields, n: number): string[] => messages(f, n).map((b) => decoder.decode(b));

/** The last value of a varint field as a signed 64-bit number (exact up to 2^53), or `fallback`. */
export const int = (f: Fields, n: number, fallback: number): number => {
  const v = f.get(n)?.at(-1);
  return typeof v === 'bigint' ? Number(BigInt.asIntN(64, v)) : fallback;
};

/** The last value of a 32-bit float field, or `fallback`. */
export const float32 = (f: Fields, n: number, fallback: number): number => {
  const v = f.get(n)?.at(-1);
  return v instanceof Uint8Array && v.length === 4 ? new DataView(v.buffer, v.byteOffset, 4).getFloat32(0, true) : fallback;
};

/** Signed varints of a repeated field, packed or not. */
export function int64s(f: Fields, n: number, model: string, what: string): number[] {
  const out: number[] = [];
  for (const v of f.get(n) ?? []) {
    if (typeof v === 'bigint') out.push(Number(BigInt.asIntN(64, v)));
    else out.push(...packedVarints(v, model, what));
  }
  return out;
}

function packedVarints(bytes: Uint8Array, model: string, what: string): number[] {
  const out: number[] = [];
  let v = 0n;
  let shift = 0n;
  for (const b of bytes) {
    v |= BigInt(b & 0x7f) << shift;
    shift += 7n;
    if ((b & 0x80) === 0) {
      out.push(Number(BigInt.asIntN(64, v)));
      v = 0n;
      shift = 0n;
    } else if (shift > 63n) throw new FlagModelError(model, `${what}: bad packed varint`);
  }
  if (shift !== 0n) throw new FlagModelError(model, `${what}: truncated packed varint`);
  return out;
}

/** 32-bit floats of a repeated field, packed or not. */
export function float32s(f: Fields, n: number, model: string, what: string): number[] {
  const out: number[] = [];
  for (const v of f.get(n) ?? []) {
    if (!(v instanceof Uint8Array) || v.length % 4 !== 0) throw new FlagModelError(model, `${what}: malformed float field ${n}`);
    const view = new DataView(v.buffer, v.byteOffset, v.length);
    for (let k = 0; k < v.length; k += 4) out.push(view.getFloat32(k, true));
  }
  return out;
}
