// An ONNX graph run by the operators of operators/: planned once at load (nodes in dependency order,
// operators built, everything that depends on constants alone computed), then run step by step.
import { FlagInputError, FlagModelError } from '../errors/index.js';
import { decodeModel, type NodeDef, type ValueInfo } from './model.js';
import { type BuildContext, type Kernel, OPERATORS, type Outputs } from './operators/index.js';
import { allocate, type DType, isFloat, size, type Tensor } from './tensor.js';

/** A float32 feed or result: row-major data and its dims. */
export interface SessionTensor {
  readonly data: Float32Array;
  readonly dims: readonly number[];
}

/** A graph input's or output's name and shape (null for a symbolic dim such as the batch). */
export interface ValueMetadata {
  readonly name: string;
  readonly shape: readonly (number | null)[] | null;
}

// The opsets whose semantics the operators follow (ReduceSum, Unsqueeze and Slice take inputs; Pad has no wrap mode).
const MIN_OPSET = 13;
const MAX_OPSET = 18;
const FLOAT = 1;

interface Step {
  readonly node: NodeDef;
  readonly kernel: Kernel;
  readonly inputs: readonly number[];
  readonly outputs: readonly number[];
  readonly buffers: Outputs;
}

/** Output buffers of one node, reused while a run asks for the same size (the batch repeats). */
function outputBuffers(): Outputs {
  const kept: Tensor[] = [];
  return {
    alloc<T extends DType>(type: T, dims: readonly number[], index = 0): Tensor<T> {
      const old = kept[index];
      if (old !== undefined && old.type === type && old.data.length === size(dims)) {
        return { type, dims, data: old.data } as Tensor<T>;
      }
      const t = allocate(type, dims);
      kept[index] = t;
      return t;
    },
  };
}

/** Fresh buffers every time: for what load time computes and keeps. */
const freshBuffers: Outputs = { alloc: (type, dims) => allocate(type, dims) };

export class JsSession {
  readonly inputNames: readonly string[];
  readonly outputNames: readonly string[];
  readonly inputMetadata: readonly ValueMetadata[];
  readonly outputMetadata: readonly ValueMetadata[];
  private readonly steps: readonly Step[];
  private readonly inputSlots: readonly number[];
  private readonly outputSlots: readonly number[];
  private readonly inputs: readonly ValueInfo[];
  /** Every value of the graph by slot: constants filled at load, the rest by each run. */
  private readonly values: (Tensor | undefined)[];
  private readonly transient: readonly number[];

  private constructor(
    private readonly name: string,
    plan: { steps: Step[]; values: (Tensor | undefined)[]; transient: number[]; inputSlots: number[]; outputSlots: number[]; inputs: readonly ValueInfo[]; outputs: readonly ValueInfo[] },
  ) {
    this.steps = plan.steps;
    this.values = plan.values;
    this.transient = plan.transient;
    this.inputSlots = plan.inputSlots;
    this.outputSlots = plan.outputSlots;
    this.inputs = plan.inputs;
    this.inputNames = plan.inputs.map((v) => v.name);
    this.outputNames = plan.outputs.map((v) => v.name);
    this.inputMetadata = plan.inputs.map((v) => ({ name: v.name, shape: v.shape }));
    this.outputMetadata = plan.outputs.map((v) => ({ name: v.name, shape: v.shape }));
  }

  /** Parses and plans an ONNX file; `name` is what errors call it. A FlagModelError for what it cannot run. */
  static async create(bytes: Uint8Array, name: string): Promise<JsSession> {
    return JsSession.fromBytes(bytes, name);
  }

  /** create(), on the calling thread. */
  static fromBytes(bytes: Uint8Array, name: string): JsSession {
    const { opset, graph } = decodeModel(bytes, name);
    if (opset < MIN_OPSET || opset > MAX_OPSET) throw new FlagModelError(name, `opset ${opset}: opsets ${MIN_OPSET} to ${MAX_OPSET} are supported`);
    for (const v of [...graph.inputs, ...graph.outputs]) {
      if (v.elemType !== FLOAT) throw new FlagModelError(name, `graph ${graph.inputs.includes(v) ? 'input' : 'output'} '${v.name}' has data type ${v.elemType}, only float32 (1) is supported`);
    }
    const slotOf = new Map<string, number>();
    const values: (Tensor | undefined)[] = [];
    const slot = (value: string): number => {
      let s = slotOf.get(value);
      if (s === undefined) {
        s = values.length;
        values.push(undefined);
        slotOf.set(value, s);
      }
      return s;
    };
    const known = new Set<string>(graph.inputs.map((v) => v.name));
    const constants = new Map(graph.initializers);
    for (const v of graph.inputs) slot(v.name);

    const nodes = ordered(graph.nodes, new Set([...known, ...constants.keys()]), name);
    const steps: Step[] = [];
    for (const node of nodes) {
      const where = `node '${node.name}' (${node.opType})`;
      const fail = (message: string): FlagModelError => new FlagModelError(name, `${where}: ${message}`);
      if (node.domain !== '' && node.domain !== 'ai.onnx') throw fail(`operator domain '${node.domain}' is not supported`);
      const builder = OPERATORS.get(node.opType);
      if (builder === undefined) throw fail(`unsupported operator '${node.opType}'`);
      const ctx: BuildContext = {
        node,
        opset,
        constant: (i) => (node.inputs[i] ? constants.get(node.inputs[i]) : undefined),
        fail,
      };
      const kernel = builder(ctx);
      const present = node.inputs.filter((i) => i !== '');
      if (present.every((i) => constants.has(i))) {
        // Depends on constants alone (a Constant, a Cast of a float16 weight): computed once, here.
        const results = run(kernel, node.inputs.map((i) => (i ? constants.get(i) : undefined)), freshBuffers, fail);
        node.outputs.forEach((o, k) => {
          if (o !== '' && results[k] !== undefined) constants.set(o, results[k]);
        });
        continue;
      }
      for (const o of node.outputs) if (o !== '') known.add(o);
      steps.push({ node, kernel, inputs: node.inputs.map((i) => (i === '' ? -1 : slot(i))), outputs: node.outputs.map((o) => (o === '' ? -1 : slot(o))), buffers: outputBuffers() });
    }
    for (const v of graph.outputs) {
      if (!known.has(v.name) && !constants.has(v.name)) throw new FlagModelError(name, `no node computes the output '${v.name}'`);
    }
    // Only the steps some output depends on run.
    const needed = new Set(graph.outputs.map((v) => v.name));
    const live: Step[] = [];
    for (let i = steps.length - 1; i >= 0; i--) {
      const s = steps[i];
      if (!s.node.outputs.some((o) => needed.has(o))) continue;
      live.unshift(s);
      for (const input of s.node.inputs) if (input !== '') needed.add(input);
    }
    // Constants the live steps read (or that are outputs) stay in their slots; the rest are per run.
    for (const [value, t] of constants) if (needed.has(value)) values[slot(value)] = t;
    const transient = values.flatMap((v, i) => (v === undefined ? [i] : []));
    return new JsSession(name, {
      steps: live,
      values,
      transient,
      inputSlots: graph.inputs.map((v) => slot(v.name)),
      outputSlots: graph.outputs.map((v) => slot(v.name)),
      inputs: graph.inputs,
      outputs: graph.outputs,
    });
  }

  /** Runs the graph; every input must be fed. Results are fresh arrays the caller may keep. */
  run(feeds: Readonly<Record<string, SessionTensor>>): Record<string, SessionTensor> {
    this.checkFeeds(feeds);
    const values = this.values;
    this.inputs.forEach((v, i) => {
      const f = feeds[v.name];
      values[this.inputSlots[i]] = { type: 'float32', dims: f.dims.slice(), data: f.data };
    });
    const args: (Tensor | undefined)[] = [];
    for (const s of this.steps) {
      args.length = s.inputs.length;
      for (let i = 0; i < s.inputs.length; i++) args[i] = s.inputs[i] < 0 ? undefined : values[s.inputs[i]];
      const results = run(s.kernel, args, s.buffers, (message) => new FlagModelError(this.name, `node '${s.node.name}' (${s.node.opType}): ${message}`));
      for (let k = 0; k < s.outputs.length; k++) if (s.outputs[k] >= 0) values[s.outputs[k]] = results[k];
    }
    const out: Record<string, SessionTensor> = {};
    this.outputNames.forEach((name, i) => {
      const t = values[this.outputSlots[i]];
      if (t === undefined || !isFloat(t)) throw new FlagModelError(this.name, `output '${name}' is ${t === undefined ? 'not computed' : `of type ${t.type}`}`);
      out[name] = { data: Float32Array.from(t.data), dims: t.dims.slice() };
    });
    // Inputs and intermediates are not kept past the run (the caller's arrays, the last batch's values).
    for (const i of this.transient) values[i] = undefined;
    return out;
  }

  /** Nothing to free beyond what the garbage collector takes; kept for InferenceSession's surface. */
  async release(): Promise<void> {}

  private checkFeeds(feeds: Readonly<Record<string, SessionTensor>>): void {
    for (const key of Object.keys(feeds)) {
      if (!this.inputNames.includes(key)) throw new FlagInputError(`feeds.${key}`, `${this.name} has no input '${key}' (inputs: ${this.inputNames.join(', ')})`);
    }
    const symbols = new Map<string, [number, string]>();
    for (const v of this.inputs) {
      const field = `feeds.${v.name}`;
      const f = feeds[v.name];
      const want = v.shape === null ? 'any shape' : `[${v.shape.map((d, i) => d ?? v.dimNames[i] ?? '?').join(', ')}]`;
      if (f === undefined) throw new FlagInputError(field, `missing: ${this.name} reads ${v.name} ${want}`);
      if (!(f.data instanceof Float32Array)) throw new FlagInputError(field, 'expected a Float32Array');
      const dims = f.dims;
      if (!Array.isArray(dims) || dims.some((d) => !Number.isInteger(d) || d < 0)) throw new FlagInputError(field, `dims ${String(dims)} are not non-negative integers`);
      if (size(dims) !== f.data.length) throw new FlagInputError(field, `${f.data.length} values for dims [${dims.join(', ')}] (${size(dims)} expected)`);
      if (v.shape === null) continue;
      const shape = v.shape;
      if (dims.length !== shape.length || dims.some((d, i) => shape[i] !== null && d !== shape[i])) {
        throw new FlagInputError(field, `dims [${dims.join(', ')}], ${this.name} reads ${want}`);
      }
      v.dimNames.forEach((sym, i) => {
        if (sym === null) return;
        const seen = symbols.get(sym);
        if (seen === undefined) symbols.set(sym, [dims[i], v.name]);
        else if (seen[0] !== dims[i]) throw new FlagInputError(field, `${sym} = ${dims[i]}, but ${seen[1]} has ${sym} = ${seen[0]}`);
      });
    }
  }
}

function run(kernel: Kernel, inputs: readonly (Tensor | undefined)[], buffers: Outputs, fail: (message: string) => FlagModelError): Tensor[] {
  try {
    return kernel(inputs, buffers);
  } catch (e) {
    if (e instanceof FlagModelError) throw e;
    throw fail((e as Error).message ?? String(e));
  }
}

/** The nodes in dependency order (file order where free), or a FlagModelError for a value nothing computes. */
function ordered(nodes: readonly NodeDef[], available: Set<string>, model: string): NodeDef[] {
  const producer = new Map<string, number>();
  nodes.forEach((n, i) => n.outputs.forEach((o) => o !== '' && producer.set(o, i)));
  for (const n of nodes) {
    for (const i of n.inputs) {
      if (i !== '' && !available.has(i) && !producer.has(i)) throw new FlagModelError(model, `node '${n.name}' (${n.opType}): input '${i}' is computed by no node`);
    }
  }
  const state = new Uint8Array(nodes.length); // 0 new, 1 visiting, 2 done
  const out: NodeDef[] = [];
  const visit = (root: number): void => {
    const stack: [number, number][] = [[root, 0]];
    while (stack.length > 0) {
      const top = stack[stack.length - 1];
      const [i, next] = top;
      if (next === 0) {
        if (state[i] === 2) {
          stack.pop();
          continue;
        }
        state[i] = 1;
      }
      const inputs = nodes[i].inputs;
      if (next < inputs.length) {
        top[1]++;
        const p = inputs[next] === '' || available.has(inputs[next]) ? undefined : producer.get(inputs[next]);
        if (p === undefined || state[p] === 2) continue;
        if (state[p] === 1) throw new FlagModelError(model, `node '${nodes[i].name}' (${nodes[i].opType}): the graph has a cycle`);
        stack.push([p, 0]);
      } else {
        state[i] = 2;
        out.push(nodes[i]);
        stack.pop();
      }
    }
  };
  for (let i = 0; i < nodes.length; i++) if (state[i] === 0) visit(i);
  return out;
}
