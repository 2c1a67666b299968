// The public entry point: FlagAvatar.create() loads and verifies the assets, starts the models on the
// page or in a worker, and solve() turns head + hand poses into a full body in the caller's world.
import { canonicalFrame, FRAME_STRIDE, type InputOptions, packFrame, type ResolvedOffsets, resolveInputOptions, type TrackingInput } from '../input/index.js';
import { backendOf, Engine, FlagModels, type LatentMode, MAX_SAMPLES, type ModelBytes, type ModelUrls, OOD_FLAGS, type OodFlag, prepareRuntime, type RuntimeOptions, type SolveBatch, type SolveRequest } from '../runtime/index.js';
import { describe, FlagDisposedError, FlagInputError, FlagLoadError } from '../errors/index.js';
import { Deadline } from './deadline.js';
import { fetchVerified, forgetFetched, isModelSet, loadManifest, type Manifest, MODEL_FOLDERS, modelSetList, type ModelSet, resolveAsset, type UrlLike } from '../loading/index.js';
import { RESIDUAL_ROWS } from '../fit/index.js';
import type { SkeletonData } from '../body/kinematics.js';
import { NUM_BETAS, NUM_JOINTS, POSE_DIM } from '../body/skeleton.js';
import { axisAngleToMatrix, matrixToAxisAngle } from '../math/rotations.js';
import { mul3 } from '../math/mat3.js';
import { DEFAULT_WORKER_TIMEOUT_MS, LatestWinsQueue, type Runner, type Superseded, type WorkerLike, WorkerRunner } from '../worker/index.js';
import { randomSeed } from '../math/rng.js';
import { FlagBody, loadBody } from './flag-body.js';
import { type ParsedPost, type PostCreateOptions, type PostSolveOptions, readPostCreateOptions, readPostOptions } from './post-options.js';
import { type FitReport, finishBody } from './post-model.js';
import { StreamState } from './stream-state.js';
import { ContactNet, type FeetOptions, type FeetReport, type FootContacts, type FootPlanter } from '../feet/index.js';
import { StreamHistory, type StreamHistoryOptions } from './stream-history.js';
import { allocateWindow, coldWindows, TEMPORAL_FILE, type TemporalReport, type TemporalSpec, type TemporalWindow, validSlots } from '../temporal/index.js';

export interface CreateOptions extends RuntimeOptions, PostCreateOptions {
  /**
   * Folder holding manifest.json, the three .onnx files and the body asset (a temporal model set adds
   * temporal.onnx, a set with a contact net contacts.onnx; its manifest says so). Default: the models
   * shipped in the package.
   */
  modelBaseUrl?: UrlLike;
  /**
   * Which trained weights: `'default'` (every training source; the weights are for non-commercial use,
   * see the model card), `'commercial'` (trained without the CC BY-NC data, for commercial use; the
   * `commercial/` folder of `modelBaseUrl`), `'temporal'` (the default data, conditioned on the last
   * second of the solve() stream; `temporal/`) or `'commercial-temporal'` (the commercial-use data,
   * temporal; `commercial-temporal/`). Default `'default'`.
   */
  model?: ModelChoice;
  /** Body mesh: `'web'` (body-web.bin, light) or `'full'` (body.bin). Same skeleton and shape space. Default `'web'`. */
  body?: 'web' | 'full';
  /** Run inference in a Web Worker (browsers). Default false. Ignored where `Worker` does not exist (Node): in-process there. */
  worker?: boolean;
  /** How device poses map to body joints. Default: WebXR viewer + hand wrist joint spaces. */
  input?: InputOptions;
  /** Default body shape for solve() and logLikelihood(), 10 betas. Default zeros. */
  betas?: ArrayLike<number>;
  /** Check every asset's size and SHA-256 against manifest.json. Default true. */
  verifyIntegrity?: boolean;
  /**
   * Longest create() may take, ms, or `Infinity`. Past it create() rejects with a FlagTimeoutError naming
   * the stage that stalled and stops what it started (downloads, the worker). Default 180000 (3 minutes).
   */
  timeoutMs?: number;
  /**
   * With `worker: true`: how long a solve may wait without a word from the worker (its replies, and
   * heartbeats between model runs of a long batch), ms, or `Infinity`. Past it the worker is taken for
   * dead (killed, hung): it is terminated, and that solve and every later call reject with a
   * FlagWorkerError. Default 15000.
   */
  workerTimeoutMs?: number;
  /** Solves run inside create() so that the first real ones do not pay for compiling the code they run. Default 2; 0 skips it. */
  warmup?: number;
}

export interface SolveOptions extends PostSolveOptions {
  /** Latent decoded as the main result. Default `'mean'`. */
  latent?: LatentMode;
  /**
   * Extra latent draws from N(mu_H, Sigma_H) for alternatives and per-joint uncertainty. With
   * `latent: 'sample'` the main result is the first draw; default 8 there, 0 otherwise. At most 64.
   */
  samples?: number;
  /** Body shape, 10 betas. Default: the avatar's `betas`. */
  betas?: ArrayLike<number>;
  /** Seed for the draws (uint32); random when omitted. */
  seed?: number;
}

/** solveBatch() options: those of solve(), and per-frame histories for streams solved together. */
export interface SolveBatchOptions extends SolveOptions {
  /**
   * One history per frame (from `createHistory()`), with `times`: frame i joins `histories[i]` at
   * `times[i]` ms and a temporal model reads its window from there, as solve() does from the avatar's
   * own stream. Without them every frame is a cold start.
   */
  histories?: readonly StreamHistory[];
  /** Per frame, ms on its stream's steady clock; required with `histories`. */
  times?: readonly number[];
}

/** One decoded body: pose parameters and the joints they give, all in the caller's world frame but `pose`. */
export interface PoseSolution {
  /** 22 x 3 local axis-angle in the canonical (model) frame, as the flow outputs it. */
  readonly pose: Float32Array;
  /** Same, with the root orientation expressed in the caller's world frame. */
  readonly worldPose: Float32Array;
  /** Root translation: body FK(betas, worldPose) + translation = `joints`. */
  readonly translation: Float32Array;
  /** 22 x 3 world joint positions, metres. The head joint (15) sits on the observed head. */
  readonly joints: Float32Array;
  /** 22 x 4 world joint rotations, quaternions (x, y, z, w) of the body model's joint frames. */
  readonly quaternions: Float32Array;
}

export type OodReport = { readonly [K in OodFlag]: boolean } & { readonly any: boolean };

export interface SolvedPose extends PoseSolution {
  readonly status: 'ok';
  readonly betas: Float32Array;
  /** Per joint, metres: RMS spread of its world position over the draws; null with fewer than 2 draws. */
  readonly uncertainty: Float32Array | null;
  /** The latent draws, decoded (empty unless `samples` > 0 or `latent: 'sample'`). */
  readonly samples: readonly PoseSolution[];
  /** Out-of-distribution flags: the result is still finite, but less trustworthy. */
  readonly ood: OodReport;
  /** The canonical frame used: world = Ry(yaw) * canonical + origin. */
  readonly canonical: { readonly yaw: number; readonly origin: readonly [number, number, number] };
  /**
   * LRA output for this frame: the latent Gaussian N(mu, exp(logSigma)^2). Null with `latent: 'zero'`,
   * no `samples` and no latent fit: nothing reads it then, so the LRA does not run.
   */
  readonly latent: { readonly mu: Float32Array; readonly logSigma: Float32Array } | null;
  /**
   * Time spent computing the request (models + FK) where it ran, ms; with `worker: true` this leaves out
   * the message round trip and any wait for the main thread, so it is the cost, not the latency.
   */
  readonly computeMs: number;
  /** What was done after the models (latent fit, smoothing, IK) and how far each wrist is from its tracker. */
  readonly fit: FitReport;
  /** The main body as the flow decoded it (after the latent fit, before smoothing and IK). */
  readonly decoded: PoseSolution;
  /** A temporal model's window for this frame (how much history it had, why it restarted); null for a per-frame model. */
  readonly temporal: TemporalReport | null;
  /**
   * With `feet: 'plant'`: each foot's contact probability this frame (the caller's `contacts`, or the
   * avatar's contact source); null otherwise.
   */
  readonly contacts: FootContacts | null;
  /** With `feet: 'plant'`: which feet are held, what was released and why, how far the body crouched; null otherwise. */
  readonly feet: FeetReport | null;
}

/** solve()'s outcome: a pose, or `{ status: 'superseded' }` when a newer request replaced this one in the queue. */
export type SolveResult = SolvedPose | Superseded;

export interface LikelihoodOptions {
  betas?: ArrayLike<number>;
  /** Frame of the pose's root orientation: `'canonical'` (like `SolvedPose.pose`, default) or `'world'` (like `worldPose`). */
  frame?: 'canonical' | 'world';
}

/** A model set's name (`MODEL_SETS`); each but the default lives in `MODEL_FOLDERS[name]` of modelBaseUrl. */
export type ModelChoice = ModelSet;

export const MODEL_FILES: Required<ModelUrls> = { lra: 'lra.onnx', generate: 'flow_generate.onnx', normalize: 'flow_normalize.onnx', temporal: TEMPORAL_FILE };
export const BODY_FILES = { web: 'body-web.bin', full: 'body.bin' } as const;
/** Major body_version whose skeleton and joint frames this library assumes. */
export const BODY_MAJOR = '1';
/** Largest |beta| accepted; the OOD flag fires from 3. */
export const MAX_ABS_BETA = 10;

// Generous: a 20 MB first load on a slow link or a busy machine is slow, not stalled.
const DEFAULT_TIMEOUT_MS = 180_000;
// The first solve compiles the code it runs (the WASM is compiled lazily) and takes several times an
// ordinary one; one more settles it. Later speed-ups come from V8 optimising over seconds, not from calls.
const DEFAULT_WARMUP = 2;
const MAX_WARMUP = 1000;
// Standing, hands in front at chest height: an ordinary frame, so warm-up runs the usual code paths.
const WARMUP_FRAME: TrackingInput = {
  head: { position: [0, 1.6, 0], quaternion: [0, 0, 0, 1] },
  leftHand: { position: [-0.2, 1.2, -0.3], quaternion: [0, 0, 0, 1] },
  rightHand: { position: [0.2, 1.2, -0.3], quaternion: [0, 0, 0, 1] },
};

/** Where the package's own models are: dist/models/ next to the bundle, public/models/ from source. */
export function defaultModelBaseUrl(): URL {
  let bundled = false;
  try {
    // Replaced by the library build (vite --mode lib); absent in plain Node, where this throws.
    bundled = (import.meta as unknown as { env: { MODE: string } }).env.MODE === 'lib';
  } catch {
    bundled = false;
  }
  return new URL(bundled ? './models/' : '../../public/models/', import.meta.url);
}

interface SolveJob {
  request: SolveRequest;
  betas: Float32Array;
  post: ParsedPost;
  /** The packed frames, kept here: the request's own buffer is transferred to the worker. */
  frames: Float64Array;
  stream: boolean;
  /** Per frame, for a temporal model. */
  temporal: TemporalReport[] | null;
}

export class FlagAvatar {
  private readonly queue: LatestWinsQueue<SolveJob, SolveBatch>;
  private disposed = false;
  // flow_normalize.onnx: fetched on the first logLikelihood(), sent with requests until one is answered.
  private normalizeFetch: Promise<Uint8Array> | null = null;
  private normalizeGiven = false;
  /**
   * A temporal model's window (`manifest.temporal`): it reads the last `window` frames at `rate` Hz of
   * the solve() stream, kept per avatar. null for a per-frame model, which reads the current frame only.
   */
  readonly temporal: TemporalSpec | null;

  private constructor(
    private readonly runner: Runner,
    private readonly offsets: ResolvedOffsets,
    private readonly defaultBetas: Float64Array,
    /** The verified manifest the assets were checked against. */
    readonly manifest: Manifest,
    /** Mesh posing and skinning for any betas. */
    readonly body: FlagBody,
    /** True when inference runs in a Web Worker. */
    readonly usesWorker: boolean,
    /** Threads the models run with: onnxruntime-web's WASM threads (1 in Node and in pages that are not cross-origin isolated); 1 with `backend: 'js'`. */
    readonly numThreads: number,
    private readonly streamState: StreamState,
    /** Where flow_normalize.onnx is, for the first logLikelihood(), and whether to verify it. */
    private readonly likelihoodModel: { readonly url: string; readonly verify: boolean },
  ) {
    this.temporal = manifest.temporal;
    this.queue = new LatestWinsQueue((job) => this.runner.solve(job.request));
  }

  static async create(options: CreateOptions = {}): Promise<FlagAvatar> {
    const offsets = resolveInputOptions(options.input, 'options.input');
    const postOptions = readPostCreateOptions(options);
    const defaultBetas = readBetas(options.betas, 'options.betas');
    const model = options.model ?? 'default';
    if (!isModelSet(model)) {
      throw new FlagInputError('options.model', `expected ${modelSetList()}, got ${describe(model)}`);
    }
    const bodyKind = options.body ?? 'web';
    if (bodyKind !== 'web' && bodyKind !== 'full') throw new FlagInputError('options.body', `expected 'web' or 'full', got ${describe(bodyKind)}`);
    const timeoutMs = options.timeoutMs ?? DEFAULT_TIMEOUT_MS;
    if (typeof timeoutMs !== 'number' || !(timeoutMs > 0)) {
      throw new FlagInputError('options.timeoutMs', `expected a positive number of milliseconds (or Infinity), got ${describe(timeoutMs)}`);
    }
    const warmup = options.warmup ?? DEFAULT_WARMUP;
    if (typeof warmup !== 'number' || !Number.isInteger(warmup) || warmup < 0 || warmup > MAX_WARMUP) {
      throw new FlagInputError('options.warmup', `expected an integer in [0, ${MAX_WARMUP}], got ${describe(warmup)}`);
    }
    const workerTimeoutMs = options.workerTimeoutMs ?? DEFAULT_WORKER_TIMEOUT_MS;
    if (typeof workerTimeoutMs !== 'number' || !(workerTimeoutMs > 0)) {
      throw new FlagInputError('options.workerTimeoutMs', `expected a positive number of milliseconds (or Infinity), got ${describe(workerTimeoutMs)}`);
    }
    const deadline = new Deadline(timeoutMs);
    if (options.cacheWasm !== undefined && typeof options.cacheWasm !== 'boolean') {
      throw new FlagInputError('options.cacheWasm', `expected true or false, got ${describe(options.cacheWasm)}`);
    }
    const runtime: RuntimeOptions = { backend: backendOf(options), executionProviders: options.executionProviders, numThreads: options.numThreads, cacheWasm: options.cacheWasm };
    // The runtime's WASM loads while the models download: the two are the bulk of create().
    const worker = beginRuntime(options.worker === true, runtime, workerTimeoutMs);
    // What a failed create() downloaded is not kept: a retry after fixing the files fetches them anew.
    const fetched: string[] = [];
    try {
      return await FlagAvatar.load(worker, runtime, options, offsets, postOptions, defaultBetas, bodyKind, warmup, deadline, fetched);
    } catch (e) {
      worker?.abandon();
      for (const url of fetched) forgetFetched(url);
      throw e;
    } finally {
      deadline.clear();
    }
  }

  private static async load(
    worker: WorkerRunner | null,
    runtime: RuntimeOptions,
    options: CreateOptions,
    offsets: ResolvedOffsets,
    postOptions: PostCreateOptions,
    defaultBetas: Float64Array,
    bodyKind: 'web' | 'full',
    warmup: number,
    deadline: Deadline,
    fetched: string[],
  ): Promise<FlagAvatar> {
    const { signal } = deadline;
    const base = resolveAsset(options.modelBaseUrl ?? defaultModelBaseUrl(), MODEL_FOLDERS[options.model ?? 'default']);
    const manifestUrl = resolveAsset(base, 'manifest.json');
    fetched.push(manifestUrl);
    const manifest = await deadline.run('manifest', loadManifest(manifestUrl, signal));
    const verify = options.verifyIntegrity ?? true;
    const temporalUrl = manifest.temporal ? resolveAsset(base, MODEL_FILES.temporal) : undefined;
    const urls: ModelUrls = {
      lra: resolveAsset(base, MODEL_FILES.lra),
      generate: resolveAsset(base, MODEL_FILES.generate),
      normalize: resolveAsset(base, MODEL_FILES.normalize),
      ...(temporalUrl ? { temporal: temporalUrl } : {}),
    };
    const bodyUrl = resolveAsset(base, manifest.bodyBase + BODY_FILES[bodyKind]);
    // A set's contact net runs on this thread (the planted feet are stream state kept here), never in the worker.
    const contactsUrl = manifest.contacts ? resolveAsset(base, manifest.contacts.file) : undefined;
    fetched.push(urls.lra, urls.generate, ...(temporalUrl ? [temporalUrl] : []), bodyUrl, ...(contactsUrl ? [contactsUrl] : []));
    // flow_normalize.onnx waits for the first logLikelihood(): a page that only solves never fetches it.
    const [lra, generate, bodyBytes, temporal, contactsBytes] = await deadline.run(
      'assets',
      Promise.all([
        fetchVerified(manifest, MODEL_FILES.lra, urls.lra, verify, signal),
        fetchVerified(manifest, MODEL_FILES.generate, urls.generate, verify, signal),
        fetchVerified(manifest, BODY_FILES[bodyKind], bodyUrl, verify, signal),
        temporalUrl ? fetchVerified(manifest, MODEL_FILES.temporal, temporalUrl, verify, signal) : Promise.resolve(undefined),
        manifest.contacts && contactsUrl ? fetchVerified(manifest, manifest.contacts.file, contactsUrl, verify, signal) : Promise.resolve(undefined),
      ]),
    );
    const contacts = manifest.contacts && contactsBytes && contactsUrl ? { net: ContactNet.fromBytes(contactsBytes, contactsUrl), tau: manifest.contacts.tau } : null;
    const body = loadBody(bodyBytes, bodyUrl, bodyKind);
    if (body.version === undefined || body.version.split('.')[0] !== BODY_MAJOR) {
      throw new FlagLoadError(bodyUrl, `unsupported body version ${JSON.stringify(body.version)} (this library needs ${BODY_MAJOR}.x)`);
    }
    if (body.version !== manifest.bodyVersion) {
      throw new FlagLoadError(bodyUrl, `body version ${body.version} does not match manifest.json (${manifest.bodyVersion})`);
    }
    const models: ModelBytes = { lra, generate, ...(temporal ? { temporal } : {}) };
    const started = await deadline.run(
      'runtime',
      finishRuntime(worker, models, urls, runtime, body.skeleton, manifest.temporal, signal),
      (late) => late.runner.release(),
    );
    const streamState = new StreamState(postOptions, manifest.temporal, contacts);
    const avatar = new FlagAvatar(started.runner, offsets, defaultBetas, manifest, body, started.worker, started.numThreads, streamState, { url: urls.normalize, verify });
    try {
      await deadline.run('warmup', avatar.warmUp(warmup));
    } catch (e) {
      await avatar.dispose().catch(() => undefined);
      throw e;
    }
    return avatar;
  }

  /** Solves a few frames so the WASM is compiled and hot before the first real solve. */
  private async warmUp(count: number): Promise<void> {
    const job = this.prepare([WARMUP_FRAME], { seed: 0 }, '', false);
    // Copies each time: a worker gets the request's buffers transferred.
    const copy = (w: TemporalWindow | undefined) => (w ? { ...w, window: w.window.slice(), visible: w.visible.slice(), valid: w.valid.slice() } : undefined);
    for (let i = 0; i < count; i++) {
      await this.runner.solve({ ...job.request, frames: job.request.frames.slice(), betas: job.request.betas.slice(), window: copy(job.request.window) });
    }
  }

  /**
   * Solves one frame. Latest wins: while a solve runs, a newer call replaces any waiting one, and the
   * replaced call resolves with `{ status: 'superseded' }`. Bad input rejects with FlagInputError.
   *
   * A stream: the avatar keeps what carries from frame to frame (smoothing, the fit's warm start, and
   * for a temporal model the tracking history its window is resampled from, at `options.time`). A
   * superseded frame still joins the history: it is tracking that happened.
   */
  async solve(input: TrackingInput, options: SolveOptions = {}): Promise<SolveResult> {
    this.checkAlive();
    const job = this.prepare([input], options, '', true);
    const batch = await this.queue.submit(job);
    if ('status' in batch) return batch;
    return this.finish(batch, 0, job);
  }

  /**
   * Starts the stream afresh (after a teleport, a recentre, a new user): the smoothing filter, the drift
   * of unseeded samples, the latent fit's warm start, a temporal model's tracking history and the
   * planted feet (`feet: 'plant'`). The next
   * solve() is a cold start: a temporal model's window then holds that frame alone (see `temporal`).
   * A gap longer than `smoothing.maxGap`, a head jump beyond `smoothing.teleportDistance` or time going
   * backwards does the same on its own.
   */
  reset(): void {
    this.streamState.reset();
  }

  /** The same as reset() (the name from before temporal models, when smoothing was what it restarted). */
  resetSmoothing(): void {
    this.reset();
  }

  /**
   * Solves many frames in one model call (offline processing, tests). Not subject to latest-wins. The
   * frames are independent: with a temporal model each is a cold start (its window holds that frame
   * alone, only the current slot valid); stream them through solve() with times for their history.
   */
  async solveBatch(inputs: readonly TrackingInput[], options: SolveBatchOptions = {}): Promise<SolvedPose[]> {
    this.checkAlive();
    if (!Array.isArray(inputs)) throw new FlagInputError('inputs', `expected an array of frames, got ${describe(inputs)}`);
    if (inputs.length === 0) return [];
    const streams = readStreams(options, inputs.length);
    const { histories: _h, times: _t, ...solveOptions } = options;
    const job = this.prepare(inputs, solveOptions, 'inputs', false, streams);
    const batch = await this.runner.solve(job.request);
    return Array.from({ length: inputs.length }, (_, i) => this.finish(batch, i, job));
  }

  /**
   * A tracking history for one stream of `solveBatch(inputs, { histories, times })` (a remote user of a
   * room). `maxGap` (s) and `teleportDistance` (m) restart it, as `options.smoothing` does for solve().
   */
  createHistory(options: StreamHistoryOptions = {}): StreamHistory {
    return new StreamHistory(this.temporal, options);
  }

  /**
   * Planted feet for a stream of `solveBatch()` frames (a remote user of a room): its own held feet and
   * contact source (the set's contact net, else the kinematic estimate), with the floor and thresholds of
   * `feet` in create() under `options`. Call `plant(avatar.body.skeleton, result.betas, result, frame)`.
   */
  createFootPlanter(options: FeetOptions = {}): FootPlanter {
    const checked = readPostCreateOptions({ feet: options }).feet ?? {};
    if ('contactSource' in checked) throw new FlagInputError('options.contactSource', 'a planter of a batch stream gets its own contact source');
    return this.streamState.newPlanter(checked);
  }

  /**
   * log p(pose | observation, betas) under the flow: sum(-z^2/2 - log(2 pi)/2) + log|det|. `pose` is 66
   * local axis-angle values; see `LikelihoodOptions.frame` for its root orientation.
   */
  async logLikelihood(pose: ArrayLike<number>, input: TrackingInput, options: LikelihoodOptions = {}): Promise<number> {
    this.checkAlive();
    const frames = new Float64Array(FRAME_STRIDE);
    packFrame(input, this.offsets, frames, 0);
    const betas = options.betas === undefined ? this.defaultBetas : readBetas(options.betas, 'options.betas');
    const poses = readPose(pose, 'pose');
    const frame = options.frame ?? 'canonical';
    if (frame === 'world') {
      // Root orientation world -> canonical: R_c = Ry(-yaw) * R_w.
      const cf = canonicalFrame(frames, 0);
      const rw = new Float64Array(9), inv = new Float64Array(9), rc = new Float64Array(9), aa = new Float64Array(3);
      axisAngleToMatrix(poses, 0, rw, 0);
      for (let r = 0; r < 3; r++) for (let c = 0; c < 3; c++) inv[r * 3 + c] = cf.rotation[c * 3 + r];
      mul3(inv, 0, rw, 0, rc, 0);
      matrixToAxisAngle(rc, 0, aa, 0);
      poses.set(aa, 0);
    } else if (frame !== 'canonical') {
      throw new FlagInputError('options.frame', `expected 'canonical' or 'world', got ${describe(frame)}`);
    }
    // No history here: a temporal model scores the frame as a cold start, like solveBatch().
    const window = this.temporal ? coldWindows(frames, 1, this.temporal.window) : undefined;
    const normalize = this.normalizeGiven ? undefined : await this.normalizeBytes();
    const ll = await this.runner.logLikelihood({ frames, betas: Float64Array.from(betas), poses, window, normalize });
    this.normalizeGiven = true;
    return ll[0];
  }


  /** flow_normalize.onnx, fetched and checked once (a failed fetch is tried again on the next call). */
  private normalizeBytes(): Promise<Uint8Array> {
    const { url, verify } = this.likelihoodModel;
    this.normalizeFetch ??= fetchVerified(this.manifest, MODEL_FILES.normalize, url, verify).catch((e: unknown) => {
      this.normalizeFetch = null;
      // Bundled apps leave it out unless asked for (it serves only this call): say how to get it.
      if (!(e instanceof FlagLoadError) || !/HTTP 404|file not found|got an HTML page/.test(e.message)) throw e;
      throw new FlagLoadError(e.url, `${e.message.slice(e.url.length + 2)} (logLikelihood() reads it; an app built with flag-avatar/vite copies it with flagAvatar({ likelihood: true }))`, { cause: e });
    });
    return this.normalizeFetch;
  }

  /** Stops the models (and the worker). Waiting and running solves reject with FlagDisposedError. */
  async dispose(): Promise<void> {
    if (this.disposed) return;
    this.disposed = true;
    this.queue.dispose();
    await this.runner.release();
  }

  private checkAlive(): void {
    if (this.disposed) throw new FlagDisposedError();
  }

  private finish(batch: SolveBatch, i: number, job: SolveJob): SolvedPose {
    const r = frameResult(batch, i, job.betas);
    // The main body gets its own arrays: with 'sample' it is also samples[0], which stays as decoded.
    const main = { pose: r.pose.slice(), worldPose: r.worldPose.slice(), translation: r.translation.slice(), joints: r.joints.slice(), quaternions: r.quaternions.slice(), canonical: r.canonical };
    const latent = batch.fitted[i] === 1;
    if (job.stream && latent) {
      const warm = { z: batch.mainZ.subarray(0, POSE_DIM), damping: batch.fitDamping[0], jacobian: batch.fitJacobian.subarray(0, RESIDUAL_ROWS * POSE_DIM), jacobianAge: batch.fitJacobianAge[0] };
      this.streamState.rememberLatent(warm, job.frames, job.post.time);
    }
    const energy = latent ? { start: batch.fitEnergy[i * 2], end: batch.fitEnergy[i * 2 + 1], jacobianAge: batch.fitJacobianAge[i] } : null;
    // On the calling thread, with worker: true too: the planted feet are stream state kept here.
    const { fit, feet } = finishBody(this.body.skeleton, this.streamState, main, job.betas, job.frames, i * FRAME_STRIDE, job.post, energy);
    const decoded: PoseSolution = { pose: r.pose, worldPose: r.worldPose, translation: r.translation, joints: r.joints, quaternions: r.quaternions };
    const contacts = feet === null ? null : { left: feet.left.contact, right: feet.right.contact };
    return { ...r, ...main, fit, decoded, temporal: job.temporal?.[i] ?? null, contacts, feet };
  }

  private prepare(inputs: readonly TrackingInput[], options: SolveOptions, prefix: string, stream: boolean, streams: BatchStreams | null = null): SolveJob {
    if (typeof options !== 'object' || options === null) throw new FlagInputError('options', `expected an object, got ${describe(options)}`);
    const latent = options.latent ?? 'mean';
    if (latent !== 'mean' && latent !== 'zero' && latent !== 'sample') {
      throw new FlagInputError('options.latent', `expected 'mean', 'zero' or 'sample', got ${describe(latent)}`);
    }
    const samples = options.samples ?? (latent === 'sample' ? 8 : 0);
    const min = latent === 'sample' ? 1 : 0;
    if (typeof samples !== 'number' || !Number.isInteger(samples) || samples < min || samples > MAX_SAMPLES) {
      throw new FlagInputError('options.samples', `expected an integer in [${min}, ${MAX_SAMPLES}], got ${describe(samples)}`);
    }
    let seed = options.seed;
    if (seed === undefined) seed = randomSeed();
    else if (typeof seed !== 'number' || !Number.isInteger(seed) || seed < 0 || seed > 0xffffffff) {
      throw new FlagInputError('options.seed', `expected an integer in [0, 2^32), got ${describe(seed)}`);
    }
    const betas = options.betas === undefined ? this.defaultBetas : readBetas(options.betas, 'options.betas');
    const post = readPostOptions(options, !stream);
    const n = inputs.length;
    const frames = new Float64Array(n * FRAME_STRIDE);
    const allBetas = new Float64Array(n * NUM_BETAS);
    for (let i = 0; i < n; i++) {
      packFrame(inputs[i], this.offsets, frames, i * FRAME_STRIDE, prefix ? `${prefix}[${i}].` : '');
      allBetas.set(betas, i * NUM_BETAS);
    }
    // Unseeded draws of a stream drift from frame to frame instead of starting afresh.
    const drawRows = latent === 'sample' ? Math.max(samples, 1) : samples;
    const noise = stream && options.seed === undefined && drawRows > 0 ? this.streamState.drift.next(n * drawRows * POSE_DIM, post.time) : undefined;
    const fit = post.latentFit ? { options: post.latentFit, warmStart: stream ? this.streamState.warmStart(frames, post.time) : null } : undefined;
    // Last, once the input is known to be good: a stream frame joins the history only then.
    const { window, temporal } = streams ? this.streamWindows(frames, n, streams) : this.windows(frames, n, stream, post.time);
    return { request: { frames, betas: allBetas, latent, samples, seed, noise, fit, window }, betas: Float32Array.from(betas), post, frames: frames.slice(), stream, temporal };
  }

  /** A temporal model's windows: from the history for a stream frame, cold starts otherwise. */
  private windows(frames: Float64Array, n: number, stream: boolean, time: number): { window?: TemporalWindow; temporal: TemporalReport[] | null } {
    const spec = this.temporal;
    if (spec === null) return { temporal: null };
    const streamed = stream ? this.streamState.streamWindow(frames, time) : null;
    const window = streamed?.window ?? coldWindows(frames, n, spec.window);
    const temporal = Array.from({ length: n }, (_, i): TemporalReport => ({ slots: spec.window, validSlots: validSlots(window, i), restart: streamed ? streamed.restart : 'batch' }));
    return { window, temporal };
  }

  /** Windows of a batch of streams: frame i joins history i at its time and reads its window there. */
  private streamWindows(frames: Float64Array, n: number, streams: BatchStreams): { window?: TemporalWindow; temporal: TemporalReport[] | null } {
    const spec = this.temporal;
    if (spec === null) return { temporal: null };
    const window = allocateWindow(n, spec.window);
    const temporal = streams.histories.map((h, i): TemporalReport => {
      const tracking = h.tracking;
      if (tracking === null || tracking.slots !== spec.window) throw new FlagInputError(`options.histories[${i}]`, 'made by an avatar of another model set');
      const restart = tracking.push(frames, i * FRAME_STRIDE, streams.times[i]);
      tracking.writeWindow(window, i);
      return { slots: spec.window, validSlots: validSlots(window, i), restart };
    });
    return { window, temporal };
  }
}

interface BatchStreams {
  readonly histories: readonly StreamHistory[];
  readonly times: readonly number[];
}

/** solveBatch()'s `histories` and `times`, checked: one of each per frame. */
function readStreams(options: SolveBatchOptions, n: number): BatchStreams | null {
  if (typeof options !== 'object' || options === null) return null;
  const { histories, times } = options;
  if (histories === undefined && times === undefined) return null;
  if (!Array.isArray(histories) || histories.length !== n || !histories.every((h) => h instanceof StreamHistory)) {
    throw new FlagInputError('options.histories', `expected ${n} histories from createHistory(), got ${describe(histories)}`);
  }
  if (!Array.isArray(times) || times.length !== n) throw new FlagInputError('options.times', `expected ${n} times in ms, got ${describe(times)}`);
  times.forEach((t, i) => {
    if (typeof t !== 'number' || !Number.isFinite(t)) throw new FlagInputError(`options.times[${i}]`, `expected a finite number of ms, got ${describe(t)}`);
  });
  if (new Set(histories).size !== n) throw new FlagInputError('options.histories', 'a history appears twice: each stream has one frame per call');
  return { histories, times };
}

/** Starts the runtime before the models are there: in a worker (returned), or in the page (null). */
function beginRuntime(wantWorker: boolean, runtime: RuntimeOptions, workerTimeoutMs: number): WorkerRunner | null {
  if (wantWorker && typeof Worker !== 'undefined') {
    // Vite (dev and build) bundles the worker from this pattern; the module needs `type: 'module'`.
    const worker = new Worker(new URL('../worker/worker.ts', import.meta.url), { type: 'module', name: 'flag-avatar' });
    const runner = WorkerRunner.open(worker as unknown as WorkerLike, workerTimeoutMs);
    runner.preload(runtime);
    return runner;
  }
  // A failed start resurfaces from FlagModels.create(), which waits for the same one.
  prepareRuntime(runtime).catch(() => undefined);
  return null;
}

async function finishRuntime(
  worker: WorkerRunner | null,
  models: ModelBytes,
  urls: ModelUrls,
  runtime: RuntimeOptions,
  skeleton: SkeletonData,
  temporal: TemporalSpec | null,
  signal: AbortSignal,
): Promise<{ runner: Runner; worker: boolean; numThreads: number }> {
  if (worker) {
    await worker.init(models, urls, runtime, skeleton, signal, temporal);
    return { runner: worker, worker: true, numThreads: worker.numThreads };
  }
  const loaded = await FlagModels.create(models, urls, runtime, temporal);
  return { runner: new Engine(loaded, skeleton), worker: false, numThreads: loaded.numThreads };
}

function readBetas(value: ArrayLike<number> | undefined, field: string): Float64Array {
  const out = new Float64Array(NUM_BETAS);
  if (value === undefined) return out;
  if (typeof value !== 'object' || value === null || typeof value.length !== 'number') {
    throw new FlagInputError(field, `expected ${NUM_BETAS} numbers, got ${describe(value)}`);
  }
  if (value.length !== NUM_BETAS) throw new FlagInputError(field, `expected ${NUM_BETAS} numbers, got length ${value.length}`);
  for (let i = 0; i < NUM_BETAS; i++) {
    const b = value[i];
    if (typeof b !== 'number' || !Number.isFinite(b)) throw new FlagInputError(field, `beta ${i} is ${describe(b)}, expected a finite number`);
    if (Math.abs(b) > MAX_ABS_BETA) throw new FlagInputError(field, `beta ${i} = ${b} is beyond ±${MAX_ABS_BETA}`);
    out[i] = b;
  }
  return out;
}

function readPose(value: ArrayLike<number>, field: string): Float32Array {
  if (typeof value !== 'object' || value === null || typeof value.length !== 'number') {
    throw new FlagInputError(field, `expected ${POSE_DIM} numbers, got ${describe(value)}`);
  }
  if (value.length !== POSE_DIM) throw new FlagInputError(field, `expected ${POSE_DIM} numbers (22 joints x axis-angle), got length ${value.length}`);
  const out = new Float32Array(POSE_DIM);
  for (let i = 0; i < POSE_DIM; i++) {
    const v = value[i];
    if (typeof v !== 'number' || !Number.isFinite(v)) throw new FlagInputError(field, `element ${i} is ${describe(v)}, expected a finite number`);
    if (Math.abs(v) > 1e3) throw new FlagInputError(field, `element ${i} = ${v} is not a plausible rotation angle`);
    out[i] = v;
  }
  return out;
}

function solution(b: SolveBatch, row: number): PoseSolution {
  const q = NUM_JOINTS * 4;
  return {
    pose: b.pose.subarray(row * POSE_DIM, (row + 1) * POSE_DIM),
    worldPose: b.worldPose.subarray(row * POSE_DIM, (row + 1) * POSE_DIM),
    translation: b.translation.subarray(row * 3, row * 3 + 3),
    joints: b.joints.subarray(row * POSE_DIM, (row + 1) * POSE_DIM),
    quaternions: b.quaternions.subarray(row * q, (row + 1) * q),
  };
}

function frameResult(b: SolveBatch, i: number, betas: Float32Array): Omit<SolvedPose, 'fit' | 'decoded' | 'temporal' | 'contacts' | 'feet'> {
  const M = b.rowsPerFrame;
  const samples: PoseSolution[] = [];
  for (let s = 0; s < b.sampleCount; s++) samples.push(solution(b, i * M + b.sampleStart + s));
  const bits = b.flags[i];
  const ood = Object.fromEntries(OOD_FLAGS.map((f, k) => [f, (bits & (1 << k)) !== 0])) as Record<OodFlag, boolean>;
  return {
    status: 'ok',
    ...solution(b, i * M),
    betas: betas.slice(),
    uncertainty: b.sampleCount >= 2 ? b.uncertainty.subarray(i * NUM_JOINTS, (i + 1) * NUM_JOINTS) : null,
    samples,
    ood: { ...ood, any: bits !== 0 },
    canonical: { yaw: b.canonical[i * 3], origin: [b.canonical[i * 3 + 1], 0, b.canonical[i * 3 + 2]] },
    latent: b.mu.length === 0 ? null : { mu: b.mu.subarray(i * POSE_DIM, (i + 1) * POSE_DIM), logSigma: b.logSigma.subarray(i * POSE_DIM, (i + 1) * POSE_DIM) },
    computeMs: b.computeMs,
  };
}
