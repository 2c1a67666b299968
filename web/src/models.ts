// onnxruntime-web sessions for the three FLAG models. The same code runs on the main thread, in a
// worker and in Node (onnxruntime-web's wasm backend; its "node" export condition picks the Node build).
import type * as Ort from 'onnxruntime-web';
import { FlagError, FlagLoadError } from './errors.js';
import { NUM_BETAS, POSE_DIM } from './kinematics.js';

export interface RuntimeOptions {
  /** onnxruntime-web execution providers, in order of preference. Default `['wasm']`. */
  executionProviders?: string[];
  /** WASM threads. Default: 1 in Node and without cross-origin isolation, else min(4, cores). */
  numThreads?: number;
}

export interface ModelBytes {
  readonly lra: Uint8Array;
  readonly generate: Uint8Array;
  readonly normalize: Uint8Array;
}

export interface ModelUrls {
  readonly lra: string;
  readonly generate: string;
  readonly normalize: string;
}

const CONDITION_INPUTS = ['observation', 'betas', 'hand_visible'];
const SIGNATURES: Record<keyof ModelBytes, { inputs: string[]; outputs: string[] }> = {
  lra: { inputs: CONDITION_INPUTS, outputs: ['mu', 'log_sigma'] },
  generate: { inputs: ['z', ...CONDITION_INPUTS], outputs: ['pose'] },
  normalize: { inputs: ['pose', ...CONDITION_INPUTS], outputs: ['z', 'logdet'] },
};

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
async function loadRuntime(executionProviders: readonly string[]): Promise<OrtModule> {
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
    start = (async () => {
      try {
        const session = await ort.InferenceSession.create(decodeBase64(TINY_MODEL), { executionProviders: ['wasm'] });
        await session.release();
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
  await startedRuntime(options);
}

/** The condition shared by all three models, batch-major float32. */
export interface Condition {
  readonly batch: number;
  readonly observation: Float32Array; // B x 3 x 9
  readonly betas: Float32Array; // B x 10
  readonly handVisible: Float32Array; // B x 2
}

export class FlagModels {
  /** Called after every model run: how a worker tells the page it is still working on a long call. */
  onRun: (() => void) | null = null;

  private constructor(
    private readonly ort: OrtModule,
    private readonly lra: Ort.InferenceSession,
    private readonly generate: Ort.InferenceSession,
    private readonly normalize: Ort.InferenceSession,
  ) {}

  static async create(bytes: ModelBytes, urls: ModelUrls, options: RuntimeOptions = {}): Promise<FlagModels> {
    const executionProviders = options.executionProviders ?? ['wasm'];
    const ort = await startedRuntime(options);
    const sessionOptions: Ort.InferenceSession.SessionOptions = { executionProviders, graphOptimizationLevel: 'all' };
    const open = async (key: keyof ModelBytes): Promise<Ort.InferenceSession> => {
      let session: Ort.InferenceSession;
      try {
        session = await ort.InferenceSession.create(bytes[key], sessionOptions);
      } catch (e) {
        throw new FlagLoadError(urls[key], `onnxruntime could not open the model: ${(e as Error).message ?? String(e)}`, { cause: e });
      }
      const sig = SIGNATURES[key];
      const same = (a: readonly string[], b: string[]): boolean => b.every((n) => a.includes(n)) && a.length === b.length;
      if (!same(session.inputNames, sig.inputs) || !same(session.outputNames, sig.outputs)) {
        await session.release();
        throw new FlagLoadError(
          urls[key],
          `unexpected model signature: inputs [${session.inputNames.join(', ')}] -> outputs [${session.outputNames.join(', ')}], ` +
            `expected [${sig.inputs.join(', ')}] -> [${sig.outputs.join(', ')}]`,
        );
      }
      return session;
    };
    // Sequential: parallel session creation has raced the runtime's start in onnxruntime-web.
    const opened: Ort.InferenceSession[] = [];
    try {
      for (const key of ['lra', 'generate', 'normalize'] as const) opened.push(await open(key));
    } catch (e) {
      await Promise.allSettled(opened.map((s) => s.release()));
      throw e;
    }
    return new FlagModels(ort, opened[0], opened[1], opened[2]);
  }

  /** WASM threads the runtime was started with. */
  get numThreads(): number {
    return configuredThreads.get(this.ort.env) ?? 1;
  }

  private feeds(c: Condition): Record<string, Ort.Tensor> {
    const { Tensor } = this.ort;
    return {
      observation: new Tensor('float32', c.observation, [c.batch, 3, 9]),
      betas: new Tensor('float32', c.betas, [c.batch, NUM_BETAS]),
      hand_visible: new Tensor('float32', c.handVisible, [c.batch, 2]),
    };
  }

  async latentRegion(c: Condition): Promise<{ mu: Float32Array; logSigma: Float32Array }> {
    const out = await this.lra.run(this.feeds(c));
    this.onRun?.();
    return { mu: out.mu.data as Float32Array, logSigma: out.log_sigma.data as Float32Array };
  }

  async decode(z: Float32Array, c: Condition): Promise<Float32Array> {
    const out = await this.generate.run({ z: new this.ort.Tensor('float32', z, [c.batch, POSE_DIM]), ...this.feeds(c) });
    this.onRun?.();
    return out.pose.data as Float32Array;
  }

  async encode(pose: Float32Array, c: Condition): Promise<{ z: Float32Array; logdet: Float32Array }> {
    const out = await this.normalize.run({ pose: new this.ort.Tensor('float32', pose, [c.batch, POSE_DIM]), ...this.feeds(c) });
    this.onRun?.();
    return { z: out.z.data as Float32Array, logdet: out.logdet.data as Float32Array };
  }

  async release(): Promise<void> {
    await Promise.all([this.lra.release(), this.generate.release(), this.normalize.release()]);
  }
}
