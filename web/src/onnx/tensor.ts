// Values flowing through a graph. Floats compute in float32; int64 tensors hold shape arithmetic and
// indices, kept as doubles (exact to 2^53, and the graphs' INT64_MAX "to the end" sentinels still
// compare as huge); bools are bytes of 0 and 1.
import { FlagModelError } from '../errors/index.js';
import { halfToFloat, halvesToFloats } from '../math/half.js';
import { type Fields, int, int64s, messages, parseMessage, strings } from './protobuf.js';

export type DType = 'float32' | 'float16' | 'int64' | 'bool';

export type TensorData<T extends DType> = T extends 'float32' | 'float16' ? Float32Array : T extends 'int64' ? Float64Array : Uint8Array;

export interface Tensor<T extends DType = DType> {
  readonly type: T;
  readonly dims: readonly number[];
  /** Row-major; a float16 tensor's values are widened to float32 at load. */
  readonly data: TensorData<T>;
}

export type FloatTensor = Tensor<'float32' | 'float16'>;

/** TensorProto.DataType codes this engine reads. */
export const DATA_TYPES: Readonly<Record<number, DType>> = { 1: 'float32', 7: 'int64', 9: 'bool', 10: 'float16' };

export const size = (dims: readonly number[]): number => {
  let n = 1;
  for (const d of dims) n *= d;
  return n;
};

export const isFloat = (t: Tensor): t is FloatTensor => t.type === 'float32' || t.type === 'float16';

export function tensor<T extends DType>(type: T, dims: readonly number[], data: TensorData<T>): Tensor<T> {
  return { type, dims, data };
}

export function allocate<T extends DType>(type: T, dims: readonly number[]): Tensor<T> {
  const n = size(dims);
  const data = (type === 'int64' ? new Float64Array(n) : type === 'bool' ? new Uint8Array(n) : new Float32Array(n)) as TensorData<T>;
  return { type, dims, data };
}

/** A TensorProto (an initializer or a Constant's value). */
export function decodeTensor(bytes: Uint8Array, model: string, context: string): { name: string; value: Tensor } {
  const t = parseMessage(bytes, model, context);
  const name = strings(t, 8)[0] ?? '';
  const what = name ? `${context} '${name}'` : context;
  const dims = int64s(t, 1, model, what);
  const code = int(t, 2, 0);
  const type = DATA_TYPES[code];
  if (type === undefined) throw new FlagModelError(model, `${what}: data type ${code} is not supported (float32, float16, int64 and bool are)`);
  if (t.has(13) || int(t, 14, 0) !== 0) throw new FlagModelError(model, `${what}: external data is not supported`);
  const count = size(dims);
  const raw = messages(t, 9)[0];
  const value = allocate(type, dims);
  const out = value.data;
  const width = type === 'float32' ? 4 : type === 'float16' ? 2 : type === 'int64' ? 8 : 1;
  if (raw !== undefined) {
    if (raw.length !== count * width) throw new FlagModelError(model, `${what}: ${raw.length} bytes for ${count} values of ${type}`);
    // raw_data is little-endian, as every platform the library runs on; the copy is aligned.
    if (type === 'float32') out.set(new Float32Array(new Uint8Array(raw).buffer));
    else if (type === 'float16') halvesToFloats(raw, 0, count, out as Float32Array);
    else if (type === 'int64') {
      const view = new DataView(raw.buffer, raw.byteOffset, raw.length);
      for (let i = 0; i < count; i++) out[i] = Number(view.getBigInt64(i * 8, true));
    } else for (let i = 0; i < count; i++) out[i] = raw[i] !== 0 ? 1 : 0;
    return { name, value };
  }
  const values = typedValues(t, type, model, what);
  if (values.length !== count) throw new FlagModelError(model, `${what}: ${values.length} values for shape [${dims.join(', ')}]`);
  for (let i = 0; i < count; i++) out[i] = values[i];
  return { name, value };
}

/** The typed repeated fields: float_data (4), int32_data (5, also float16 bits and bools), int64_data (7). */
function typedValues(t: Fields, type: DType, model: string, what: string): number[] {
  if (type === 'float32') {
    const out: number[] = [];
    for (const v of t.get(4) ?? []) {
      if (!(v instanceof Uint8Array)) throw new FlagModelError(model, `${what}: malformed float_data`);
      const view = new DataView(v.buffer, v.byteOffset, v.length);
      for (let k = 0; k + 4 <= v.length; k += 4) out.push(view.getFloat32(k, true));
    }
    return out;
  }
  if (type === 'int64') return int64s(t, 7, model, what);
  const ints = int64s(t, 5, model, what);
  return type === 'float16' ? ints.map(halfToFloat) : ints.map((v) => (v !== 0 ? 1 : 0));
}
