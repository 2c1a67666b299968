// ModelProto, GraphProto, NodeProto, AttributeProto and ValueInfoProto: the parts of an ONNX file that
// running a graph needs. Field numbers are onnx.proto3's.
import { FlagModelError } from '../errors/index.js';
import { type Fields, float32, float32s, int, int64s, messages, parseMessage, strings } from './protobuf.js';
import { decodeTensor, type Tensor } from './tensor.js';

export type Attribute =
  | { readonly kind: 'float'; readonly value: number }
  | { readonly kind: 'int'; readonly value: number }
  | { readonly kind: 'string'; readonly value: string }
  | { readonly kind: 'tensor'; readonly value: Tensor }
  | { readonly kind: 'floats'; readonly value: readonly number[] }
  | { readonly kind: 'ints'; readonly value: readonly number[] }
  | { readonly kind: 'other'; readonly value: number };

export interface NodeDef {
  readonly name: string;
  readonly opType: string;
  readonly domain: string;
  /** '' for an omitted optional input. */
  readonly inputs: readonly string[];
  readonly outputs: readonly string[];
  readonly attributes: ReadonlyMap<string, Attribute>;
}

export interface ValueInfo {
  readonly name: string;
  /** TensorProto.DataType code, 0 where the file gives none. */
  readonly elemType: number;
  /** Numeric dims, null for a symbolic or unknown one; null for an unknown rank. */
  readonly shape: readonly (number | null)[] | null;
  /** The symbolic dims' names ('B'), null where numeric. */
  readonly dimNames: readonly (string | null)[];
}

export interface GraphDef {
  readonly nodes: readonly NodeDef[];
  readonly initializers: ReadonlyMap<string, Tensor>;
  /** Graph inputs that are not initializers. */
  readonly inputs: readonly ValueInfo[];
  readonly outputs: readonly ValueInfo[];
}

export interface ModelDef {
  /** Opset version of the default (ai.onnx) domain, 0 if the file names none. */
  readonly opset: number;
  readonly graph: GraphDef;
  readonly metadata: ReadonlyMap<string, string>;
}

// AttributeProto.AttributeType
const ATTRIBUTE_TYPES: Record<number, 'float' | 'int' | 'string' | 'tensor' | 'floats' | 'ints'> = { 1: 'float', 2: 'int', 3: 'string', 4: 'tensor', 6: 'floats', 7: 'ints' };

const decoder = new TextDecoder();

function decodeAttribute(f: Fields, model: string, what: string): Attribute {
  const type = int(f, 20, 0);
  switch (ATTRIBUTE_TYPES[type]) {
    case 'float':
      return { kind: 'float', value: float32(f, 2, 0) };
    case 'int':
      return { kind: 'int', value: int(f, 3, 0) };
    case 'string':
      return { kind: 'string', value: decoder.decode(messages(f, 4)[0] ?? new Uint8Array(0)) };
    case 'tensor': {
      const t = messages(f, 5)[0];
      if (t === undefined) throw new FlagModelError(model, `${what}: tensor attribute without a tensor`);
      return { kind: 'tensor', value: decodeTensor(t, model, what).value };
    }
    case 'floats':
      return { kind: 'floats', value: float32s(f, 7, model, what) };
    case 'ints':
      return { kind: 'ints', value: int64s(f, 8, model, what) };
    default:
      return { kind: 'other', value: type };
  }
}

function decodeValueInfo(bytes: Uint8Array, model: string): ValueInfo {
  const v = parseMessage(bytes, model, 'value info');
  const name = strings(v, 1)[0] ?? '';
  const typeBytes = messages(v, 2)[0];
  const tensorBytes = typeBytes && messages(parseMessage(typeBytes, model, `type of '${name}'`), 1)[0];
  if (!tensorBytes) return { name, elemType: 0, shape: null, dimNames: [] };
  const t = parseMessage(tensorBytes, model, `type of '${name}'`);
  const elemType = int(t, 1, 0);
  const shapeBytes = messages(t, 2)[0];
  if (!shapeBytes) return { name, elemType, shape: null, dimNames: [] };
  const dims = messages(parseMessage(shapeBytes, model, `shape of '${name}'`), 1).map((d) => parseMessage(d, model, `shape of '${name}'`));
  return {
    name,
    elemType,
    shape: dims.map((d) => (d.has(1) ? int(d, 1, 0) : null)),
    dimNames: dims.map((d) => (d.has(1) ? null : (strings(d, 2)[0] ?? null))),
  };
}

function decodeNode(bytes: Uint8Array, index: number, model: string): NodeDef {
  const n = parseMessage(bytes, model, `node ${index}`);
  const opType = strings(n, 4)[0] ?? '';
  const name = strings(n, 3)[0] || `#${index}`;
  const attributes = new Map<string, Attribute>();
  for (const a of messages(n, 5)) {
    const f = parseMessage(a, model, `${opType} attribute`);
    const attrName = strings(f, 1)[0] ?? '';
    attributes.set(attrName, decodeAttribute(f, model, `node '${name}' (${opType}) attribute '${attrName}'`));
  }
  return { name, opType, domain: strings(n, 7)[0] ?? '', inputs: strings(n, 1), outputs: strings(n, 2), attributes };
}

/** Decodes an ONNX file; `name` is what errors call it. Throws FlagModelError on bytes that do not parse. */
export function decodeModel(bytes: Uint8Array, name: string): ModelDef {
  if (bytes.length === 0) throw new FlagModelError(name, 'empty file');
  const modelMsg = parseMessage(bytes, name, 'model');
  const graphBytes = messages(modelMsg, 7)[0];
  if (graphBytes === undefined) throw new FlagModelError(name, 'no graph (not an ONNX model)');
  let opset = 0;
  for (const o of messages(modelMsg, 8)) {
    const f = parseMessage(o, name, 'opset import');
    const domain = strings(f, 1)[0] ?? '';
    if (domain === '' || domain === 'ai.onnx') opset = int(f, 2, 0);
  }
  const metadata = new Map<string, string>();
  for (const entry of messages(modelMsg, 14)) {
    const e = parseMessage(entry, name, 'metadata');
    metadata.set(strings(e, 1)[0] ?? '', strings(e, 2)[0] ?? '');
  }
  const graph = parseMessage(graphBytes, name, 'graph');
  const initializers = new Map<string, Tensor>();
  for (const b of messages(graph, 5)) {
    const { name: init, value } = decodeTensor(b, name, 'initializer');
    initializers.set(init, value);
  }
  return {
    opset,
    metadata,
    graph: {
      nodes: messages(graph, 1).map((b, i) => decodeNode(b, i, name)),
      initializers,
      inputs: messages(graph, 11).map((b) => decodeValueInfo(b, name)).filter((v) => !initializers.has(v.name)),
      outputs: messages(graph, 12).map((b) => decodeValueInfo(b, name)),
    },
  };
}
