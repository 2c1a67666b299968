// Sessions for the FLAG models, run by onnxruntime-web or by the library's TypeScript engine
// (onnx/). The same code runs on the main thread, in a worker and in Node (onnxruntime-web's
// wasm backend; its "node" export condition picks the Node build).
import type * as Ort from 'onnxruntime-web';
import { describe, FlagError, FlagInputError, FlagLoadError } from '../errors/index.js';
import { NUM_BETAS, POSE_DIM } from '../body/skeleton.js';
import type { TemporalSpec, TemporalWindow } from '../temporal/index.js';
import { JsSession, type SessionTensor, type ValueMetadata } from '../onnx/index.js';
import { withCachedWasm } from './wasm-cache.js';

/** What runs the models; see {@link RuntimeOptions.backend}. */
export type InferenceBackend = 'auto' | 'js' | 'onnxruntime';

export interface RuntimeOptions {
  /**
   * What runs the models.
   * - `'auto'` (the default in browsers unless `executionProviders` is given): the models open at once in the
   *   library's TypeScript engine, which runs the first solves, while onnxruntime-web loads in the
   *   background; from the moment it has opened a model, that model runs there. Both compute in float32
   *   and agree to its rounding (the parity tests), so the handover does not show. The first pose comes
   *   without waiting for the 14.8 MB WASM (seconds on a first visit, a second even from cache). If
   *   onnxruntime-web cannot start (a blocked WASM fetch, say), the TypeScript engine keeps running.
   * - `'onnxruntime'` (the default in Node, and when `executionProviders` is given): onnxruntime-web only, with
   *   threads where the page is cross-origin isolated and WebGPU if asked for; create() waits for it.
   * - `'js'`: the TypeScript engine only: onnxruntime-web is never imported nor its WASM fetched, and
   *   the models open in milliseconds, but each run takes several times as long (no SIMD, one thread;
   *   the options below are ignored). For pages that solve a few poses rather than a stream.
   */
  backend?: InferenceBackend;
  /** onnxruntime-web execution providers, in order of preference. Default `['wasm']`. */
  executionProviders?: string[];
  /** WASM threads. Default: 1 in Node and without cross-origin isolation, else min(4, cores). */
  numThreads?: number;
  /**
   * Also keep onnxruntime-web's WASM in the Cache API (`flag-avatar-ort-<version>`), for where the
   * HTTP cache cannot hold it (a private window): downloaded once, not again for another worker or
   * visit. Default true; browsers in a secure context. `false` leaves it to the HTTP cache.
   */
  cacheWasm?: boolean;
}

export interface ModelBytes {
  readonly lra: Uint8Array;
  readonly generate: Uint8Array;
  /** flow_normalize.onnx: here, or later through `provideNormalize()`; only `encode()` reads it. */
  readonly normalize?: Uint8Array;
  /** temporal.onnx, for a temporal model set only. */
  readonly temporal?: Uint8Array;
}

export interface ModelUrls {
  readonly lra: string;
  readonly generate: string;
  readonly normalize: string;
  readonly temporal?: string;
}

type ModelKey = keyof ModelBytes;

const CONDITION_INPUTS = ['observation', 'betas', 'hand_visible'];
const WINDOW_INPUTS = ['window', 'window_visible', 'window_valid'];

/** Input and output names of each model; a temporal set's three FLAG models read `temporal` too. */
function signatures(temporal: boolean): Record<ModelKey, { inputs: string[]; outputs: string[] }> {
  const cond = temporal ? [...CONDITION_INPUTS, 'temporal'] : CONDITION_INPUTS;
  return {
    lra: { inputs: cond, outputs: ['mu', 'log_sigma'] },
    generate: { inputs: ['z', ...cond], outputs: ['pose'] },
    normalize: { inputs: ['pose', ...cond], outputs: ['z', 'logdet'] },
    temporal: { inputs: WINDOW_INPUTS, outputs: ['temporal'] },
  };
}

function defaultThreads(): number {
  const g = globalThis as { crossOriginIsolated?: boolean; navigator?: { hardwareConcurrency?: number }; process?: unknown };
  if (g.process !== undefined || g.crossOriginIsolated !== true) return 1;
  return Math.max(1, Math.min(4, g.navigator?.hardwareConcurrency ?? 1));
}

type OrtModule = typeof Ort;

// A variable specifier: bundlers leave it alone and Node resolves the package's "node" export.
const NODE_ORT = 'onnxruntime-web';

function isNode(): boolean {
  const p = (globalThis as { process?: { versions?: { node?: string } } }).process;
  return typeof p?.versions?.node === 'string';
}

/**
 * onnxruntime-web, imported on first use. Browsers get the WASM-only build unless WebGPU is asked for.
 * A dynamic import also puts the runtime in a chunk of its own: its WASM threads load the chunk that
 * holds it, which then is not the app's (or the worker's) entry with its DOM code and message handler.
 */
export async function loadRuntime(executionProviders: readonly string[]): Promise<OrtModule> {
  try {
    if (isNode()) return (await import(/* @vite-ignore */ NODE_ORT)) as OrtModule;
    if (executionProviders.includes('webgpu')) return await import('onnxruntime-web/webgpu');
    return await import('onnxruntime-web/wasm');
  } catch (e) {
    throw new FlagError(`onnxruntime-web could not be loaded: ${(e as Error).message ?? String(e)}`, { cause: e });
  }
}

// env.wasm.numThreads is global to each runtime build and read when its wasm first loads.
const configuredThreads = new WeakMap<OrtModule['env'], number>();
// The one-time start of each runtime build's WASM, shared by prepareRuntime() and FlagModels.create().
const started = new WeakMap<OrtModule['env'], Promise<void>>();

// The smallest model there is (one Identity op, opset 17): opening it makes onnxruntime-web fetch,
// compile and start its WASM (and threads) without any of our models.
const TINY_MODEL = 'CAgSADo3ChAKAXgSAXkiCElkZW50aXR5EgF3Wg8KAXgSCgoICAESBAoCCAFiDwoBeRIKCggIARIECgIIAUIECgAQEQ==';

function decodeBase64(b64: string): Uint8Array {
  const bin = atob(b64);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}

async function startedRuntime(options: RuntimeOptions): Promise<OrtModule> {
  const ort = await loadRuntime(options.executionProviders ?? ['wasm']);
  if (!configuredThreads.has(ort.env)) {
    const threads = options.numThreads ?? defaultThreads();
    ort.env.wasm.numThreads = threads;
    configuredThreads.set(ort.env, threads);
  }
  let start = started.get(ort.env);
  if (!start) {
    const open = async (): Promise<void> => {
      const session = await ort.InferenceSession.create(decodeBase64(TINY_MODEL), { executionProviders: ['wasm'] });
      await session.release();
    };
    start = (async () => {
      try {
        await (options.cacheWasm === false ? open() : withCachedWasm(ort.env.versions.web ?? 'unknown', open));
      } catch (e) {
        throw new FlagError(`onnxruntime-web could not start its WASM: ${(e as Error).message ?? String(e)}`, { cause: e });
      }
    })();
    started.set(ort.env, start);
  }
  await start;
  return ort;
}

/**
 * Starts onnxruntime-web ahead of the models: imports it, fetches and compiles its WASM and starts its
 * threads, so that work overlaps the model downloads. `FlagModels.create()` waits for it (or does it).
 */
export async function prepareRuntime(options: RuntimeOptions = {}): Promise<void> {
  // 'auto' starts it once its models are open: its WASM compile would compete with the first solves.
  if (backendOf(options) !== 'onnxruntime') return;
  await startedRuntime(options);
}

/** `options.backend`, checked, with its default. */
export function backendOf(options: RuntimeOptions): InferenceBackend {
  // Node reads the WASM from disk in a second and serves batches: onnxruntime from the start there.
  const backend = options.backend ?? (options.executionProviders === undefined && !isNode() ? 'auto' : 'onnxruntime');
  if (backend !== 'auto' && backend !== 'js' && backend !== 'onnxruntime') {
    throw new FlagInputError('options.backend', `expected 'auto', 'js' or 'onnxruntime', got ${describe(backend)}`);
  }
  return backend;
}

/** What FlagModels needs of a session, whichever backend runs it. */
interface ModelSession {
  readonly inputNames: readonly string[];
  readonly outputNames: readonly string[];
  readonly inputMetadata: readonly ValueMetadata[];
  readonly outputMetadata: readonly ValueMetadata[];
  run(feeds: Record<string, SessionTensor>): Promise<Record<string, SessionTensor>>;
  release(): Promise<void>;
}

interface Backend {
  readonly numThreads: number;
  /** Opens one model; `url` names it in errors. */
  open(model: Uint8Array, url: string): Promise<ModelSession>;
  /** 'auto': settles once every model opened so far runs in onnxruntime-web (or it failed to start). */
  readonly handover?: () => Promise<void>;
}

function jsBackend(): Backend {
  return {
    numThreads: 1,
    async open(model, url) {
      let session: JsSession;
      try {
        session = await JsSession.create(model, url);
      } catch (e) {
        throw new FlagLoadError(url, `the TypeScript engine could not open the model: ${(e as Error).message ?? String(e)}`, { cause: e });
      }
      return {
        inputNames: session.inputNames,
        outputNames: session.outputNames,
        inputMetadata: session.inputMetadata,
        outputMetadata: session.outputMetadata,
        run: async (feeds) => session.run(feeds),
        release: () => session.release(),
      };
    },
  };
}

/**
 * The TypeScript engine now, onnxruntime-web once it has the model open. Its sessions open one after
 * another in the background (parallel creation has raced the runtime's start), after every model the
 * solve needs has opened in the TypeScript engine.
 */
function handoverBackend(options: RuntimeOptions): Backend {
  const js = jsBackend();
  let ort: Promise<Backend> | null = null;
  let queue: Promise<void> = Promise.resolve();
  let failed = false;
  return {
    numThreads: options.numThreads ?? defaultThreads(),
    handover: () => queue,
    async open(model, url) {
      const first = await js.open(model, url);
      let current = first;
      let released = false;
      // From a later task: the page's first solve comes before the runtime's import and WASM compile.
      queue = queue.then(() => new Promise((next) => setTimeout(next, 0))).then(async () => {
        if (released || failed) return;
        let next: ModelSession;
        try {
          ort ??= ortBackend(options);
          next = await (await ort).open(model, url);
        } catch {
          failed = true; // the TypeScript engine goes on running every model
          return;
        }
        if (released) await next.release();
        else current = next;
      });
      return {
        ...first,
        run: (feeds) => current.run(feeds),
        release: async () => {
          released = true;
          await current.release();
        },
      };
    },
  };
}

/** Fixed dims as numbers, symbolic ones (the batch) as null. */
function ortMetadata(meta: readonly Ort.InferenceSession.ValueMetadata[] | undefined): ValueMetadata[] {
  return (meta ?? []).map((m) => ({ name: m.name, shape: m.isTensor ? m.shape.map((d) => (typeof d === 'number' && d >= 0 ? d : null)) : null }));
}

async function ortBackend(options: RuntimeOptions): Promise<Backend> {
  const ort = await startedRuntime(options);
  const sessionOptions: Ort.InferenceSession.SessionOptions = { executionProviders: options.executionProviders ?? ['wasm'], graphOptimizationLevel: 'all' };
  return {
    numThreads: configuredThreads.get(ort.env) ?? 1,
    async open(model, url) {
      let session: Ort.InferenceSession;
      try {
        session = await ort.InferenceSession.create(model, sessionOptions);
      } catch (e) {
        throw new FlagLoadError(url, `onnxruntime could not open the model: ${(e as Error).message ?? String(e)}`, { cause: e });
      }
      return {
        inputNames: session.inputNames,
        outputNames: session.outputNames,
        inputMetadata: ortMetadata(session.inputMetadata),
        outputMetadata: ortMetadata(session.outputMetadata),
        async run(feeds) {
          const tensors = Object.fromEntries(Object.entries(feeds).map(([k, v]) => [k, new ort.Tensor('float32', v.data, [...v.dims])]));
          const out = await session.run(tensors);
          return Object.fromEntries(Object.entries(out).map(([k, t]) => [k, { data: t.data as Float32Array, dims: t.dims }]));
        },
        release: () => session.release(),
      };
    },
  };
}

/** The condition shared by all three models, batch-major float32. */
export interface Condition {
  readonly batch: number;
  readonly observation: Float32Array; // B x 3 x 9
  readonly betas: Float32Array; // B x 10
  readonly handVisible: Float32Array; // B x 2
  /** B x F: temporal.onnx's output for each frame's window; a temporal model's only. */
  readonly temporal?: Float32Array;
}

/** Fixed (numeric) dimensions of a model input or output; symbolic ones (the batch) are null. */
function dims(meta: readonly ValueMetadata[], name: string): readonly (number | null)[] | null {
  return meta.find((v) => v.name === name)?.shape ?? null;
}

export class FlagModels {
  /** Called after every model run: how a worker tells the page it is still working on a long call. */
  onRun: (() => void) | null = null;
  // flow_normalize.onnx serves only logLikelihood(): opened on its first call, not before the first solve.
  private normalize: Promise<ModelSession> | null = null;
  private normalizeBytes: Uint8Array | undefined;
  private released = false;

  private constructor(
    private readonly backend: Backend,
    private readonly openModel: (key: ModelKey, model: Uint8Array | undefined) => Promise<ModelSession>,
    private readonly lra: ModelSession,
    private readonly generate: ModelSession,
    private readonly window: ModelSession | null,
    /** The window a temporal model reads, null for a per-frame model. */
    readonly temporal: TemporalSpec | null,
  ) {}

  /**
   * Opens the models the solve needs (flow_normalize.onnx waits for the first `encode()`). With
   * `temporal` (the manifest's entry) it opens temporal.onnx too and checks that every graph has the
   * temporal inputs and the sizes the manifest gives; without, that none has them.
   */
  static async create(bytes: ModelBytes, urls: ModelUrls, options: RuntimeOptions = {}, temporal: TemporalSpec | null = null): Promise<FlagModels> {
    const kind = backendOf(options);
    const backend = kind === 'js' ? jsBackend() : kind === 'auto' ? handoverBackend(options) : await ortBackend(options);
    const sigs = signatures(temporal !== null);
    const open = async (key: ModelKey, model = bytes[key]): Promise<ModelSession> => {
      const url = urls[key] ?? key;
      if (!model) throw new FlagLoadError(url, 'missing: the manifest describes a temporal model, which needs it');
      const session = await backend.open(model, url);
      const problem = signatureProblem(session, sigs[key], temporal);
      if (problem !== null) {
        await session.release();
        throw new FlagLoadError(url, problem);
      }
      return session;
    };
    // Sequential: parallel session creation has raced the runtime's start in onnxruntime-web.
    const opened: ModelSession[] = [];
    const keys: ModelKey[] = temporal ? ['lra', 'generate', 'temporal'] : ['lra', 'generate'];
    try {
      for (const key of keys) opened.push(await open(key));
    } catch (e) {
      await Promise.allSettled(opened.map((s) => s.release()));
      throw e;
    }
    const models = new FlagModels(backend, open, opened[0], opened[1], opened[2] ?? null, temporal);
    if (bytes.normalize) models.provideNormalize(bytes.normalize);
    return models;
  }

  /** flow_normalize.onnx's bytes, for the first `encode()` (kept only until it opens; later ones ignored). */
  provideNormalize(bytes: Uint8Array): void {
    if (!this.normalize) this.normalizeBytes ??= bytes;
  }

  /** Threads the backend runs the models with (onnxruntime-web's, for 'auto'). */
  get numThreads(): number {
    return this.backend.numThreads;
  }

  /**
   * Settles once the models opened so far run in onnxruntime-web ('auto'; or it could not start and the
   * TypeScript engine goes on); at once for the other backends.
   */
  handover(): Promise<void> {
    return this.backend.handover?.() ?? Promise.resolve();
  }

  private feeds(c: Condition): Record<string, SessionTensor> {
    const feeds: Record<string, SessionTensor> = {
      observation: { data: c.observation, dims: [c.batch, 3, 9] },
      betas: { data: c.betas, dims: [c.batch, NUM_BETAS] },
      hand_visible: { data: c.handVisible, dims: [c.batch, 2] },
    };
    if (this.temporal) {
      if (!c.temporal || c.temporal.length !== c.batch * this.temporal.features) {
        throw new FlagError(`a temporal model needs ${this.temporal.features} temporal features per frame in its condition`);
      }
      feeds.temporal = { data: c.temporal, dims: [c.batch, this.temporal.features] };
    }
    return feeds;
  }

  /** temporal.onnx: the B x F `temporal` condition of B windows (a temporal model only). */
  async temporalFeatures(w: TemporalWindow): Promise<Float32Array> {
    const spec = this.temporal;
    if (!this.window || !spec) throw new FlagError('this is a per-frame model: it reads no window');
    if (w.slots !== spec.window) throw new FlagError(`window of ${w.slots} slots, the model reads ${spec.window}`);
    const out = await this.window.run({
      window: { data: w.window, dims: [w.batch, w.slots, 3, 9] },
      window_visible: { data: w.visible, dims: [w.batch, w.slots, 2] },
      window_valid: { data: w.valid, dims: [w.batch, w.slots] },
    });
    this.onRun?.();
    const features = out.temporal.data;
    if (features.length !== w.batch * spec.features) throw new FlagError(`temporal.onnx gave ${features.length / w.batch} features per frame, manifest.json says ${spec.features}`);
    return features;
  }

  async latentRegion(c: Condition): Promise<{ mu: Float32Array; logSigma: Float32Array }> {
    const out = await this.lra.run(this.feeds(c));
    this.onRun?.();
    return { mu: out.mu.data, logSigma: out.log_sigma.data };
  }

  async decode(z: Float32Array, c: Condition): Promise<Float32Array> {
    const out = await this.generate.run({ z: { data: z, dims: [c.batch, POSE_DIM] }, ...this.feeds(c) });
    this.onRun?.();
    return out.pose.data;
  }

  async encode(pose: Float32Array, c: Condition): Promise<{ z: Float32Array; logdet: Float32Array }> {
    const normalize = await this.normalizeSession();
    const out = await normalize.run({ pose: { data: pose, dims: [c.batch, POSE_DIM] }, ...this.feeds(c) });
    this.onRun?.();
    return { z: out.z.data, logdet: out.logdet.data };
  }

  private normalizeSession(): Promise<ModelSession> {
    if (this.released) return Promise.reject(new FlagError('the models have been released'));
    if (!this.normalize) {
      const bytes = this.normalizeBytes;
      if (!bytes) return Promise.reject(new FlagError('flow_normalize.onnx was not given: logLikelihood() needs it'));
      const opening = this.openModel('normalize', bytes);
      opening.then(() => {
        if (this.normalize === opening) this.normalizeBytes = undefined;
      }, () => undefined);
      // A failed open is not kept: the next call reports it again rather than a stale promise.
      opening.catch(() => {
        if (this.normalize === opening) this.normalize = null;
      });
      this.normalize = opening;
    }
    return this.normalize;
  }

  async release(): Promise<void> {
    this.released = true;
    const normalize = this.normalize?.catch(() => null);
    this.normalize = null;
    await Promise.all([this.lra.release(), this.generate.release(), this.window?.release(), normalize?.then((s) => s?.release())]);
  }
}

/** Why a session does not fit `sig` (and the manifest's window sizes), or null when it does. */
function signatureProblem(session: ModelSession, sig: { inputs: string[]; outputs: string[] }, temporal: TemporalSpec | null): string | null {
  const same = (a: readonly string[], b: string[]): boolean => b.every((n) => a.includes(n)) && a.length === b.length;
  if (!same(session.inputNames, sig.inputs) || !same(session.outputNames, sig.outputs)) {
    const reads = session.inputNames.includes('temporal');
    const hint = reads && !temporal
      ? ' (a temporal model: its manifest.json needs a "temporal" entry)'
      : !reads && temporal && sig.inputs.includes('temporal')
        ? ' (a per-frame model in a set whose manifest.json says it is temporal)'
        : '';
    return (
      `unexpected model signature: inputs [${session.inputNames.join(', ')}] -> outputs [${session.outputNames.join(', ')}], ` +
      `expected [${sig.inputs.join(', ')}] -> [${sig.outputs.join(', ')}]${hint}`
    );
  }
  if (!temporal) return null;
  // Sizes the graph fixes must be the manifest's (where the runtime reports them).
  const expect: [readonly ValueMetadata[], string, (number | null)[]][] = [
    [session.inputMetadata, 'temporal', [null, temporal.features]],
    [session.inputMetadata, 'window', [null, temporal.window, 3, 9]],
    [session.inputMetadata, 'window_visible', [null, temporal.window, 2]],
    [session.inputMetadata, 'window_valid', [null, temporal.window]],
    [session.outputMetadata, 'temporal', [null, temporal.features]],
  ];
  for (const [meta, name, want] of expect) {
    const got = dims(meta, name);
    if (got === null) continue;
    const differs = got.length !== want.length || got.some((d, i) => d !== null && want[i] !== null && d !== want[i]);
    if (differs) {
      const show = (d: readonly (number | null)[]) => `[${d.map((x) => x ?? 'B').join(', ')}]`;
      return `${name} has shape ${show(got)}, manifest.json's temporal entry (window ${temporal.window}, features ${temporal.features}) needs ${show(want)}`;
    }
  }
  return null;
}
