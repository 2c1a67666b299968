// Reader of the FLAGBODY binary body format (docs/body-format.md): magic, u32 version, u32 header
// length, JSON header, then little-endian arrays at 16-byte aligned absolute offsets.
import { BodyAssetError } from './errors.js';
import { BODY_NUM_BETAS, BODY_NUM_JOINTS, JOINT_PARENTS } from './skeleton.js';
import { halvesToFloats } from '../math/half.js';

export const BODY_FORMAT_VERSION = 1;
const MAGIC = 'FLAGBODY';
const PREAMBLE = 16;
const ITEM_SIZE: Record<string, number> = { f32: 4, f16: 2, u16: 2, u32: 4, i32: 4 };

export interface BodyArrayEntry {
  name: string;
  dtype: string;
  shape: number[];
  offset: number;
  bytes?: number;
}

/** The JSON header; fields beyond these are kept as read. */
export interface BodyHeader {
  format_version: number;
  body_version: string;
  units?: string;
  up?: string;
  joint_names?: string[];
  parents?: number[];
  arrays: BodyArrayEntry[];
  [key: string]: unknown;
}

/** Decoded arrays as host typed arrays (DataView reads, so host byte order does not matter); float16 is widened to float32. */
export interface BodyAssetData {
  header: BodyHeader;
  numVertices: number;
  numFaces: number;
  vTemplate: Float32Array; // V*3
  shapedirs: Float32Array; // V*3*10
  jointsTemplate: Float32Array; // 22*3
  jointShapedirs: Float32Array; // 22*3*10
  parents: Int32Array; // 22
  skinIndices: Uint16Array; // V*4
  skinWeights: Float32Array; // V*4
  faces: Uint32Array; // F*3
  uv: Float32Array; // V*2
  normals: Float32Array; // V*3
  posedirs: Float32Array | null; // V*3*189 or absent
}

type Typed = Float32Array | Uint16Array | Uint32Array | Int32Array;

function decodeArray(dv: DataView, e: BodyArrayEntry, count: number): Typed {
  const o = e.offset;
  switch (e.dtype) {
    case 'f32': {
      const a = new Float32Array(count);
      for (let i = 0; i < count; i++) a[i] = dv.getFloat32(o + 4 * i, true);
      return a;
    }
    case 'f16':
      return halvesToFloats(new Uint8Array(dv.buffer, dv.byteOffset, dv.byteLength), o, count);
    case 'u16': {
      const a = new Uint16Array(count);
      for (let i = 0; i < count; i++) a[i] = dv.getUint16(o + 2 * i, true);
      return a;
    }
    case 'u32': {
      const a = new Uint32Array(count);
      for (let i = 0; i < count; i++) a[i] = dv.getUint32(o + 4 * i, true);
      return a;
    }
    default: {
      const a = new Int32Array(count);
      for (let i = 0; i < count; i++) a[i] = dv.getInt32(o + 4 * i, true);
      return a;
    }
  }
}

// name -> allowed dtypes and shape (V = vertices, F = faces, P = pose features)
const SPECS: Record<string, { dtypes: string[]; shape: (number | 'V' | 'F' | 'P')[]; required: boolean }> = {
  v_template: { dtypes: ['f32'], shape: ['V', 3], required: true },
  shapedirs: { dtypes: ['f32', 'f16'], shape: ['V', 3, BODY_NUM_BETAS], required: true },
  joints_template: { dtypes: ['f32'], shape: [BODY_NUM_JOINTS, 3], required: true },
  joint_shapedirs: { dtypes: ['f32'], shape: [BODY_NUM_JOINTS, 3, BODY_NUM_BETAS], required: true },
  parents: { dtypes: ['i32'], shape: [BODY_NUM_JOINTS], required: true },
  skin_indices: { dtypes: ['u16'], shape: ['V', 4], required: true },
  skin_weights: { dtypes: ['f32'], shape: ['V', 4], required: true },
  faces: { dtypes: ['u32', 'u16'], shape: ['F', 3], required: true },
  uv: { dtypes: ['f32'], shape: ['V', 2], required: true },
  normals: { dtypes: ['f32'], shape: ['V', 3], required: true },
  posedirs: { dtypes: ['f32', 'f16'], shape: ['V', 3, 'P'], required: false },
};
export const POSE_FEATURES = (BODY_NUM_JOINTS - 1) * 9;

/** Parses and validates a body file; `source` (URL or path) is named in every error. */
export function readBodyAsset(input: ArrayBuffer | ArrayBufferView, source = '<buffer>'): BodyAssetData {
  const bytes =
    input instanceof ArrayBuffer
      ? new Uint8Array(input)
      : new Uint8Array(input.buffer, input.byteOffset, input.byteLength);
  const fail = (field: string, message: string): never => {
    throw new BodyAssetError(source, field, message);
  };
  if (bytes.byteLength < PREAMBLE) fail('magic', `file is ${bytes.byteLength} bytes, too short for a body file`);
  const magic = String.fromCharCode(...bytes.subarray(0, 8));
  if (magic !== MAGIC) fail('magic', `expected ${JSON.stringify(MAGIC)}, got ${JSON.stringify(magic)}`);
  const dv = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const version = dv.getUint32(8, true);
  if (version !== BODY_FORMAT_VERSION) {
    fail('format_version', `file has format version ${version}, this reader supports ${BODY_FORMAT_VERSION}`);
  }
  const headerLength = dv.getUint32(12, true);
  if (PREAMBLE + headerLength > bytes.byteLength) fail('header', `header length ${headerLength} runs past the end of the file`);
  let header: BodyHeader;
  try {
    header = JSON.parse(new TextDecoder().decode(bytes.subarray(PREAMBLE, PREAMBLE + headerLength))) as BodyHeader;
  } catch (e) {
    throw new BodyAssetError(source, 'header', `invalid JSON (${(e as Error).message})`, { cause: e });
  }
  if (typeof header !== 'object' || header === null || !Array.isArray(header.arrays)) fail('header.arrays', 'missing or not a list');
  if (header.format_version !== version) fail('header.format_version', `${String(header.format_version)} != ${version}`);
  if (typeof header.body_version !== 'string') fail('header.body_version', 'missing');

  const entries = new Map<string, BodyArrayEntry>();
  for (const [i, e] of header.arrays.entries()) {
    if (typeof e?.name !== 'string') fail(`header.arrays[${i}]`, 'missing name');
    if (!(e.dtype in ITEM_SIZE)) fail(`${e.name}.dtype`, `unknown dtype ${JSON.stringify(e.dtype)}`);
    if (!Array.isArray(e.shape) || !e.shape.every((s) => Number.isInteger(s) && s >= 0)) {
      fail(`${e.name}.shape`, `invalid shape ${JSON.stringify(e.shape)}`);
    }
    const nbytes = e.shape.reduce((a, b) => a * b, 1) * ITEM_SIZE[e.dtype];
    if (!Number.isInteger(e.offset) || e.offset % 16 !== 0 || e.offset < PREAMBLE + headerLength) {
      fail(`${e.name}.offset`, `invalid offset ${JSON.stringify(e.offset)}`);
    }
    if (e.offset + nbytes > bytes.byteLength) {
      fail(`${e.name}.offset`, `array ends at byte ${e.offset + nbytes}, file has ${bytes.byteLength} (truncated?)`);
    }
    entries.set(e.name, e);
  }
  const vt = entries.get('v_template');
  const fc = entries.get('faces');
  const dims = { V: vt?.shape[0] ?? -1, F: fc?.shape[0] ?? -1, P: POSE_FEATURES };
  const out: Record<string, Typed> = {};
  for (const [name, spec] of Object.entries(SPECS)) {
    const e = entries.get(name);
    if (!e) {
      if (spec.required) fail(name, 'required array is missing');
      continue;
    }
    if (!spec.dtypes.includes(e.dtype)) fail(name, `dtype ${e.dtype} not in ${spec.dtypes.join('/')}`);
    const expected = spec.shape.map((s) => (typeof s === 'string' ? dims[s] : s));
    if (e.shape.length !== expected.length || e.shape.some((s, k) => s !== expected[k])) {
      fail(name, `shape [${e.shape.join(', ')}] != expected [${expected.join(', ')}]`);
    }
    const count = e.shape.reduce((a, b) => a * b, 1);
    out[name] = decodeArray(dv, e, count);
  }
  const V = dims.V;
  const F = dims.F;
  if (V > 65535) fail('v_template', `${V} vertices exceed the u16 skin index range`);
  const parents = out.parents as Int32Array;
  for (let j = 0; j < BODY_NUM_JOINTS; j++) {
    if (parents[j] !== JOINT_PARENTS[j]) fail('parents', 'kinematic tree differs from the SMPL body tree');
  }
  const faces = out.faces instanceof Uint32Array ? out.faces : Uint32Array.from(out.faces);
  for (let i = 0; i < faces.length; i++) if (faces[i] >= V) fail('faces', `vertex index ${faces[i]} >= ${V}`);
  const si = out.skin_indices as Uint16Array;
  const sw = out.skin_weights as Float32Array;
  for (let v = 0; v < V; v++) {
    let s = 0;
    for (let k = 0; k < 4; k++) {
      const w = sw[4 * v + k];
      if (!(w >= 0)) fail('skin_weights', `vertex ${v} has weight ${w}`);
      if (si[4 * v + k] >= BODY_NUM_JOINTS) fail('skin_indices', `vertex ${v} has joint index ${si[4 * v + k]}`);
      s += w;
    }
    if (Math.abs(s - 1) > 1e-4) fail('skin_weights', `vertex ${v} weights sum to ${s}, not 1`);
  }
  for (const name of ['v_template', 'shapedirs', 'joints_template', 'joint_shapedirs', 'uv', 'normals']) {
    const a = out[name];
    for (let i = 0; i < a.length; i++) if (!Number.isFinite(a[i])) fail(name, 'contains NaN or infinite values');
  }
  return {
    header,
    numVertices: V,
    numFaces: F,
    vTemplate: out.v_template as Float32Array,
    shapedirs: out.shapedirs as Float32Array,
    jointsTemplate: out.joints_template as Float32Array,
    jointShapedirs: out.joint_shapedirs as Float32Array,
    parents,
    skinIndices: si,
    skinWeights: sw,
    faces,
    uv: out.uv as Float32Array,
    normals: out.normals as Float32Array,
    posedirs: (out.posedirs as Float32Array | undefined) ?? null,
  };
}
