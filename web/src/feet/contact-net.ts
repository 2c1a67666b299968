// contacts.onnx run on the calling thread, without onnxruntime: the planter is synchronous, and the graph
// is a few small matrices (export/flag_avatar/feet/onnx.py). The ONNX decoder (onnx/) gives the
// graph's initializers, node list and metadata; the nodes run in order on one row of features, in
// double. Only Gemm, MatMul, Add, Relu and Sigmoid exist here; anything else is a FlagModelError.
import { FlagModelError } from '../errors/index.js';
import { decodeModel, type Tensor } from '../onnx/index.js';

interface Initializer {
  readonly dims: readonly number[];
  readonly data: Float32Array;
}

/** One step of the plan: reads the value `input`, writes `output` (both activation rows). */
type Step =
  | { readonly op: 'affine'; readonly input: string; readonly output: string; readonly w: Float32Array; readonly k: number; readonly n: number; readonly wT: boolean; readonly bias: Float32Array | null; readonly alpha: number; readonly beta: number }
  | { readonly op: 'add'; readonly input: string; readonly output: string; readonly bias: Float32Array }
  | { readonly op: 'relu' | 'sigmoid'; readonly input: string; readonly output: string };

const SUPPORTED = ['Gemm', 'MatMul', 'Add', 'Relu', 'Sigmoid'];

/** The contact net of contacts.onnx: features (one row) in, per-foot contact probabilities out. */
export class ContactNet {
  /** Features per row the graph reads. */
  readonly inputSize: number;
  /** Values per row it writes ([left, right] for the contact net). */
  readonly outputSize: number;
  /** Time constant of the features' velocity filter, s, from the file's metadata (null if absent). */
  readonly tau: number | null;
  /** Version of the feature function the net was trained on, from the file's metadata (null if absent). */
  readonly featureVersion: number | null;
  private readonly steps: readonly Step[];
  private readonly inputName: string;
  private readonly outputName: string;
  private readonly values = new Map<string, Float64Array>();

  private constructor(model: string, steps: Step[], sizes: Map<string, number>, input: string, output: string, meta: ReadonlyMap<string, string>) {
    this.steps = steps;
    this.inputName = input;
    this.outputName = output;
    this.inputSize = sizes.get(input) ?? 0;
    this.outputSize = sizes.get(output) ?? 0;
    for (const [name, size] of sizes) this.values.set(name, new Float64Array(size));
    const num = (key: string): number | null => {
      const v = meta.get(key);
      if (v === undefined) return null;
      const x = Number(v);
      if (!Number.isFinite(x)) throw new FlagModelError(model, `metadata '${key}': not a number (${JSON.stringify(v)})`);
      return x;
    };
    this.tau = num('tau');
    this.featureVersion = num('feature_version');
  }

  /** Parses contacts.onnx; `name` is what errors call the file. Throws FlagModelError on bad bytes or ops. */
  static fromBytes(bytes: Uint8Array | ArrayBuffer, name = 'contacts.onnx'): ContactNet {
    const data = bytes instanceof Uint8Array ? bytes : new Uint8Array(bytes);
    const { graph, metadata: meta } = decodeModel(data, name);
    const floats = (n: string, t: Tensor): Initializer => {
      if (t.type !== 'float32' && t.type !== 'float16') throw new FlagModelError(name, `initializer '${n}': data type ${t.type}, only float32 is supported`);
      return { dims: t.dims, data: t.data as Float32Array };
    };
    const inits = new Map<string, Initializer>([...graph.initializers].map(([n, t]) => [n, floats(n, t)]));
    const inputs = graph.inputs.map((v) => v.name);
    const outputs = graph.outputs.map((v) => v.name);
    if (inputs.length !== 1 || outputs.length !== 1) {
      throw new FlagModelError(name, `expected one input and one output, got ${inputs.length} and ${outputs.length}`);
    }
    const sizes = new Map<string, number>();
    const steps: Step[] = [];
    const need = (n: string): Initializer => {
      const t = inits.get(n);
      if (!t) throw new FlagModelError(name, `'${n}' is not an initializer (only one activation row flows through the graph)`);
      return t;
    };
    const rowSize = (value: string, op: string): number => {
      const s = sizes.get(value);
      if (s === undefined) throw new FlagModelError(name, `${op}: input '${value}' is computed by no earlier node`);
      return s;
    };
    const vector = (t: Initializer, n: number, what: string): Float32Array => {
      if (t.data.length !== n || t.dims.filter((d) => d !== 1).length > 1) {
        throw new FlagModelError(name, `${what}: shape [${t.dims.join(', ')}], expected [${n}]`);
      }
      return t.data;
    };
    // The graph input's row size comes from the first node that reads it.
    for (const node of graph.nodes) {
      const op = node.opType;
      const ins = node.inputs;
      const outs = node.outputs;
      if (!SUPPORTED.includes(op)) throw new FlagModelError(name, `unsupported operator '${op}' (supported: ${SUPPORTED.join(', ')})`);
      if (outs.length !== 1) throw new FlagModelError(name, `${op}: expected one output, got ${outs.length}`);
      if (node.domain !== '' && node.domain !== 'ai.onnx') throw new FlagModelError(name, `${op}: operator domain '${node.domain}'`);
      const attrInt = (key: string, fallback: number): number => {
        const a = node.attributes.get(key);
        return a?.kind === 'int' ? a.value : fallback;
      };
      const attrFloat = (key: string, fallback: number): number => {
        const a = node.attributes.get(key);
        return a?.kind === 'float' ? a.value : fallback;
      };
      const input = ins[0] ?? '';
      const output = outs[0];
      if (op === 'Gemm' || op === 'MatMul') {
        const w = need(ins[1] ?? '');
        if (w.dims.length !== 2) throw new FlagModelError(name, `${op}: weight '${ins[1]}' has ${w.dims.length} dimensions, expected 2`);
        if (op === 'Gemm' && attrInt('transA', 0) !== 0) throw new FlagModelError(name, 'Gemm: transA = 1 is not supported');
        const wT = op === 'Gemm' && attrInt('transB', 0) !== 0;
        const [k, n] = wT ? [w.dims[1], w.dims[0]] : [w.dims[0], w.dims[1]];
        if (input === inputs[0] && !sizes.has(input)) sizes.set(input, k);
        const got = rowSize(input, op);
        if (got !== k) throw new FlagModelError(name, `${op}: '${input}' has ${got} values, the weight expects ${k}`);
        const c = op === 'Gemm' && ins[2] ? vector(need(ins[2]), n, `${op} bias '${ins[2]}'`) : null;
        steps.push({ op: 'affine', input, output, w: w.data, k, n, wT, bias: c, alpha: op === 'Gemm' ? attrFloat('alpha', 1) : 1, beta: op === 'Gemm' ? attrFloat('beta', 1) : 1 });
        sizes.set(output, n);
      } else if (op === 'Add') {
        const [a, b] = [ins[0] ?? '', ins[1] ?? ''];
        const [act, bias] = inits.has(a) ? [b, a] : [a, b];
        const n = rowSize(act, op);
        steps.push({ op: 'add', input: act, output, bias: vector(need(bias), n, `Add '${bias}'`) });
        sizes.set(output, n);
      } else {
        sizes.set(output, rowSize(input, op));
        steps.push({ op: op === 'Relu' ? 'relu' : 'sigmoid', input, output });
      }
    }
    if (!sizes.has(inputs[0])) throw new FlagModelError(name, `no node reads the input '${inputs[0]}'`);
    if (!sizes.has(outputs[0])) throw new FlagModelError(name, `no node computes the output '${outputs[0]}'`);
    return new ContactNet(name, steps, sizes, inputs[0], outputs[0], meta);
  }

  /** Runs the graph on one row of `inputSize` features, writing `outputSize` values into `out`. */
  run(features: ArrayLike<number>, out: { [i: number]: number; readonly length: number }): void {
    const x = this.values.get(this.inputName) as Float64Array;
    for (let i = 0; i < x.length; i++) x[i] = features[i];
    for (const s of this.steps) {
      const src = this.values.get(s.input) as Float64Array;
      const dst = this.values.get(s.output) as Float64Array;
      if (s.op === 'affine') {
        const { w, k, n, wT, bias, alpha, beta } = s;
        for (let j = 0; j < n; j++) {
          let acc = 0;
          if (wT) for (let i = 0; i < k; i++) acc += src[i] * w[j * k + i];
          else for (let i = 0; i < k; i++) acc += src[i] * w[i * n + j];
          dst[j] = alpha * acc + (bias ? beta * bias[j] : 0);
        }
      } else if (s.op === 'add') {
        for (let j = 0; j < dst.length; j++) dst[j] = src[j] + s.bias[j];
      } else if (s.op === 'relu') {
        for (let j = 0; j < dst.length; j++) dst[j] = src[j] > 0 ? src[j] : 0;
      } else {
        for (let j = 0; j < dst.length; j++) dst[j] = 1 / (1 + Math.exp(-src[j]));
      }
    }
    const y = this.values.get(this.outputName) as Float64Array;
    for (let j = 0; j < y.length; j++) out[j] = y[j];
  }
}
