// The solver proper: canonicalise packed frames, run LRA + flow, forward kinematics, map back to the
// caller's world. Inputs and outputs are flat typed arrays so the same object serves the main thread,
// a worker (transferable buffers) and Node. Input validation happened before (input/tracking-input.ts).
import { type CanonicalFrame, canonicalFrame, canonicalObservation, DEVICE_STRIDE, FRAME_STRIDE } from '../input/index.js';
import { forwardKinematics, restJointsFor, type SkeletonData } from '../body/kinematics.js';
import { HEAD_JOINT, NUM_BETAS, NUM_JOINTS, POSE_DIM } from '../body/skeleton.js';
import { mul3, mulVec3 } from '../math/mat3.js';
import { sigmaFromLog } from '../math/gaussian.js';
import { matrixToAxisAngle, matrixToQuaternion } from '../math/rotations.js';
import type { Condition, FlagModels } from './flag-models.js';
import { NormalRng } from '../math/rng.js';
import { fitLatent, type LatentFitOptions, type LatentFitResult, type LatentFitWarmStart } from '../fit/index.js';
import { FlagError } from '../errors/index.js';
import type { TemporalWindow } from '../temporal/index.js';

/**
 * Which latent code is decoded as the main result.
 * - `'mean'`: mu_H, the centre of the latent region the LRA predicts (the most likely pose).
 * - `'zero'`: z = 0, the flow's prior mode given the condition, ignoring the LRA.
 * - `'sample'`: a draw from N(mu_H, Sigma_H).
 */
export type LatentMode = 'mean' | 'zero' | 'sample';

export interface SolveRequest {
  /** n packed frames (input/tracking-input.ts). */
  readonly frames: Float64Array;
  /** n x 10. */
  readonly betas: Float64Array;
  readonly latent: LatentMode;
  /** Latent samples per frame drawn from N(mu_H, Sigma_H), 0..MAX_SAMPLES. */
  readonly samples: number;
  readonly seed: number;
  /**
   * Standard normals for the draws, used instead of `seed`'s (frame by frame, then draw by draw, 66
   * each): how solve() keeps unseeded samples continuous across frames.
   */
  readonly noise?: Float32Array;
  /**
   * Fit the main row's latent to the tracked hands (Eq. 10), starting from `warmStart` (z: n x 66, with
   * the damping and Jacobian the previous frame's fit ended with) or from the main latent.
   */
  readonly fit?: { readonly options: LatentFitOptions; readonly warmStart: FitWarmStart | null };
  /**
   * A temporal model's window of each frame (n of them), built by the caller: from the avatar's history
   * for a stream frame, a cold start for batch calls. Ignored by a per-frame model.
   */
  readonly window?: TemporalWindow;
}

export interface FitWarmStart extends LatentFitWarmStart {
  readonly z: Float32Array;
}

export interface LikelihoodRequest {
  readonly frames: Float64Array;
  readonly betas: Float64Array;
  /** n x 66, local axis-angle in the canonical frame. */
  readonly poses: Float32Array;
  /** As in SolveRequest. */
  readonly window?: TemporalWindow;
  /** flow_normalize.onnx, with the first requests: the page fetches it on the first logLikelihood(). */
  readonly normalize?: Uint8Array;
}

/** Out-of-distribution reasons, one bit each in `SolveBatch.flags`. */
export const OOD_FLAGS = ['leftHandFar', 'rightHandFar', 'headHeight', 'headUpsideDown', 'betas', 'numerical'] as const;
export type OodFlag = (typeof OOD_FLAGS)[number];

/** Heuristic limits of the training distribution, used only for flags. */
export const OOD_LIMITS = {
  /** Metres from the head joint to a tracked wrist. */
  handDistance: 1.2,
  /** Head joint height above the floor, metres. */
  headHeight: [0.5, 2.2] as const,
  /** Largest |beta|. */
  betas: 3,
} as const;

export const MAX_SAMPLES = 64;

/** Results for n frames; "rows" are the decoded latents per frame (main first, then the samples). */
export interface SolveBatch {
  readonly n: number;
  readonly rowsPerFrame: number;
  /** Row index of the first sample within a frame, and how many there are. */
  readonly sampleStart: number;
  readonly sampleCount: number;
  /** Per row: canonical-frame local axis-angle (66). */
  readonly pose: Float32Array;
  /** Per row: world-frame local axis-angle (66), root orientation in world. */
  readonly worldPose: Float32Array;
  /** Per row: root translation (3) so that FK(betas, worldPose) + translation = world joints. */
  readonly translation: Float32Array;
  /** Per row: world joint positions (22 x 3). */
  readonly joints: Float32Array;
  /** Per row: world joint rotations as quaternions (22 x 4, x y z w). */
  readonly quaternions: Float32Array;
  /** Per frame: RMS spread of world joint positions over the samples (22), zeros when < 2 samples. */
  readonly uncertainty: Float32Array;
  /** Per frame: canonical frame (yaw, origin x, origin z). */
  readonly canonical: Float64Array;
  /** Per frame: LRA output (66 + 66); empty when the request needed no LRA run (see `needsLatentRegion`). */
  readonly mu: Float32Array;
  readonly logSigma: Float32Array;
  /** Per frame: OOD bit set (bit i = OOD_FLAGS[i]). */
  readonly flags: Uint8Array;
  /** Per frame: the main row's latent as decoded (after the fit, when it ran) (66). */
  readonly mainZ: Float32Array;
  /** Per frame: 1 when the latent fit ran (a hand was tracked), else 0. */
  readonly fitted: Uint8Array;
  /** Per frame: the fit's damping at the end, for the next frame's warm start. */
  readonly fitDamping: Float64Array;
  /** Per frame: the fit's Jacobian at the end (24 x 66) and its age in frames, for the next frame's warm start. */
  readonly fitJacobian: Float64Array;
  readonly fitJacobianAge: Int16Array;
  /** Per frame: the fit's objective at its start and end (2), zeros without a fit. */
  readonly fitEnergy: Float64Array;
  /** Wall time of the whole batch where it ran (models + FK), ms: excludes any worker round trip. */
  computeMs: number;
}

/** Every typed array of a SolveBatch, for postMessage transfer lists. */
export function batchBuffers(b: SolveBatch): ArrayBuffer[] {
  return [b.pose, b.worldPose, b.translation, b.joints, b.quaternions, b.uncertainty, b.canonical, b.mu, b.logSigma, b.flags, b.mainZ, b.fitted, b.fitDamping, b.fitJacobian, b.fitJacobianAge, b.fitEnergy].map(
    (a) => a.buffer as ArrayBuffer,
  );
}

const LOG_2PI = Math.log(2 * Math.PI);

export class Engine {
  // onnxruntime sessions are not re-entrant; every model call goes through this chain.
  private chain: Promise<unknown> = Promise.resolve();

  constructor(
    private readonly models: FlagModels,
    private readonly skeleton: SkeletonData,
  ) {}

  private serial<T>(fn: () => Promise<T>): Promise<T> {
    const next = this.chain.then(fn, fn);
    this.chain = next.catch(() => undefined);
    return next;
  }

  solve(req: SolveRequest): Promise<SolveBatch> {
    return this.serial(() => this.solveNow(req));
  }

  logLikelihood(req: LikelihoodRequest): Promise<Float64Array> {
    return this.serial(() => this.likelihoodNow(req));
  }

  release(): Promise<void> {
    return this.serial(() => this.models.release());
  }

  private async condition(frames: Float64Array, betas: Float64Array, n: number, window: TemporalWindow | undefined) {
    const obs = new Float32Array(n * 27);
    const vis = new Float32Array(n * 2);
    const betas32 = new Float32Array(n * NUM_BETAS);
    const cfs = [];
    for (let i = 0; i < n; i++) {
      const cf = canonicalFrame(frames, i * FRAME_STRIDE);
      cfs.push(cf);
      canonicalObservation(frames, i * FRAME_STRIDE, cf, obs, i * 27, vis, i * 2);
    }
    for (let k = 0; k < n * NUM_BETAS; k++) betas32[k] = betas[k];
    // One temporal.onnx run per request: its features then ride along with every decode of the frame.
    let temporal: Float32Array | undefined;
    if (this.models.temporal) {
      if (!window || window.batch !== n) throw new FlagError(`a temporal model needs the window of each of the ${n} frames`);
      temporal = Float32Array.from(await this.models.temporalFeatures(window));
    }
    const cond: Condition = { batch: n, observation: obs, betas: betas32, handVisible: vis, temporal };
    return { cond, cfs };
  }

  private async likelihoodNow(req: LikelihoodRequest): Promise<Float64Array> {
    if (req.normalize) this.models.provideNormalize(req.normalize);
    const n = req.frames.length / FRAME_STRIDE;
    const { cond } = await this.condition(req.frames, req.betas, n, req.window);
    const { z, logdet } = await this.models.encode(req.poses, cond);
    const out = new Float64Array(n);
    for (let i = 0; i < n; i++) {
      let s = logdet[i];
      for (let k = 0; k < POSE_DIM; k++) {
        const v = z[i * POSE_DIM + k];
        s += -0.5 * v * v - 0.5 * LOG_2PI;
      }
      // A pose the flow cannot map is infinitely unlikely, not NaN.
      out[i] = Number.isNaN(s) ? -Infinity : s;
    }
    return out;
  }

  // One solve, step by step: condition -> latent region -> latents -> latent fit -> decode -> world.
  private async solveNow(req: SolveRequest): Promise<SolveBatch> {
    const started = performance.now();
    const n = req.frames.length / FRAME_STRIDE;
    const rows = rowLayout(req);
    const flags = new Uint8Array(n);
    const { cond, cfs } = await this.condition(req.frames, req.betas, n, req.window);
    const { mu, logSigma } = needsLatentRegion(req) ? await this.latentRegion(cond, flags) : { mu: new Float32Array(0), logSigma: new Float32Array(0) };
    const z = drawLatents(req, mu, logSigma, n, rows);
    const main = await this.fitMainRows(req, cond, mu, logSigma, z, rows);
    const pose = await this.decodeRows(z, cond, rows, main.fit, flags);
    const out: SolveBatch = {
      n,
      rowsPerFrame: rows.perFrame,
      sampleStart: rows.sampleStart,
      sampleCount: rows.sampleCount,
      pose,
      worldPose: new Float32Array(n * rows.perFrame * POSE_DIM),
      translation: new Float32Array(n * rows.perFrame * 3),
      joints: new Float32Array(n * rows.perFrame * POSE_DIM),
      quaternions: new Float32Array(n * rows.perFrame * NUM_JOINTS * 4),
      uncertainty: new Float32Array(n * NUM_JOINTS),
      canonical: new Float64Array(n * 3),
      mu,
      logSigma,
      flags,
      mainZ: main.mainZ,
      fitted: main.fitted,
      fitDamping: main.fitDamping,
      fitJacobian: main.fitJacobian,
      fitJacobianAge: main.fitJacobianAge,
      fitEnergy: main.fitEnergy,
      computeMs: 0,
    };
    this.placeInWorld(req, cfs, out);
    out.computeMs = performance.now() - started;
    return out;
  }

  /** The LRA's N(mu, Sigma) per frame; non-finite entries become 0 and flag the frame `numerical`. */
  private async latentRegion(cond: Condition, flags: Uint8Array): Promise<{ mu: Float32Array; logSigma: Float32Array }> {
    const lra = await this.models.latentRegion(cond);
    const mu = Float32Array.from(lra.mu);
    const logSigma = Float32Array.from(lra.logSigma);
    for (let i = 0; i < cond.batch; i++) {
      for (let k = i * POSE_DIM; k < (i + 1) * POSE_DIM; k++) {
        if (!Number.isFinite(mu[k]) || !Number.isFinite(logSigma[k])) {
          flags[i] |= bit('numerical');
          mu[k] = Number.isFinite(mu[k]) ? mu[k] : 0;
          logSigma[k] = Number.isFinite(logSigma[k]) ? logSigma[k] : 0;
        }
      }
    }
    return { mu, logSigma };
  }

  /**
   * The latent fit of each frame's main row, when asked for: writes the fitted z into the main rows of
   * `z` and returns what the batch reports about it (the main latents either way).
   */
  private async fitMainRows(req: SolveRequest, cond: Condition, mu: Float32Array, logSigma: Float32Array, z: Float32Array, rows: RowLayout): Promise<MainRows> {
    const n = cond.batch;
    const M = rows.perFrame;
    const mainZ = new Float32Array(n * POSE_DIM);
    for (let i = 0; i < n; i++) mainZ.set(z.subarray(i * M * POSE_DIM, i * M * POSE_DIM + POSE_DIM), i * POSE_DIM);
    const main: MainRows = {
      fit: null,
      mainZ,
      fitted: new Uint8Array(n),
      fitDamping: new Float64Array(n),
      fitJacobian: new Float64Array(0),
      fitJacobianAge: new Int16Array(n).fill(-1),
      fitEnergy: new Float64Array(n * 2),
    };
    if (!req.fit) return main;
    const warm = req.fit.warmStart;
    const fit = await this.fitMain(req.fit, cond, req.betas, mu, logSigma, warm?.z ?? mainZ, warm ?? undefined);
    mainZ.set(fit.z);
    main.fitDamping.set(fit.damping);
    for (let i = 0; i < n; i++) {
      main.fitEnergy[i * 2] = fit.energyStart[i];
      main.fitEnergy[i * 2 + 1] = fit.energyEnd[i];
    }
    for (let i = 0; i < n; i++) {
      z.set(fit.z.subarray(i * POSE_DIM, (i + 1) * POSE_DIM), i * M * POSE_DIM);
      main.fitted[i] = cond.handVisible[i * 2] > 0.5 || cond.handVisible[i * 2 + 1] > 0.5 ? 1 : 0;
    }
    return { ...main, fit, fitJacobian: fit.jacobian, fitJacobianAge: fit.jacobianAge };
  }

  /** Poses of every row; non-finite values become 0 and flag their frame `numerical`. */
  private async decodeRows(z: Float32Array, cond: Condition, rows: RowLayout, fit: LatentFitResult | null, flags: Uint8Array): Promise<Float32Array> {
    const M = rows.perFrame;
    // The fit already decoded its result; with no draws on top there is nothing left to decode.
    const pose = fit && M === 1 ? fit.pose : Float32Array.from(await this.models.decode(z, repeatCondition(cond, M)));
    for (let row = 0; row < cond.batch * M; row++) {
      for (let k = row * POSE_DIM; k < (row + 1) * POSE_DIM; k++) {
        if (!Number.isFinite(pose[k])) {
          pose[k] = 0;
          flags[Math.floor(row / M)] |= bit('numerical');
        }
      }
    }
    return pose;
  }

  /**
   * Forward kinematics of every row and the map back to the caller's world: joints, rotations, world
   * pose and root translation per row; canonical frame, OOD flags and the samples' spread per frame.
   */
  private placeInWorld(req: SolveRequest, cfs: readonly CanonicalFrame[], out: SolveBatch): void {
    const M = out.rowsPerFrame;
    const pose = out.pose;
    const rest = new Float64Array(POSE_DIM);
    const joints = new Float64Array(POSE_DIM);
    const rots = new Float64Array(NUM_JOINTS * 9);
    const worldRot = new Float64Array(9);
    const v = new Float64Array(3);
    const w = new Float64Array(3);
    const aa = new Float64Array(3);
    for (let i = 0; i < out.n; i++) {
      const cf = cfs[i];
      const fo = i * FRAME_STRIDE;
      out.canonical[i * 3] = cf.yaw;
      out.canonical[i * 3 + 1] = cf.origin[0];
      out.canonical[i * 3 + 2] = cf.origin[2];
      out.flags[i] |= oodFlags(req.frames, fo, req.betas, i * NUM_BETAS);
      restJointsFor(this.skeleton, req.betas, i * NUM_BETAS, rest);
      const headY = req.frames[fo + 2];
      for (let r = 0; r < M; r++) {
        const row = i * M + r;
        forwardKinematics(this.skeleton.parents, rest, pose, row * POSE_DIM, joints, rots);
        // Canonical translation putting the FK head on the observed head at (0, headY, 0).
        const tx = -joints[HEAD_JOINT * 3], ty = headY - joints[HEAD_JOINT * 3 + 1], tz = -joints[HEAD_JOINT * 3 + 2];
        for (let j = 0; j < NUM_JOINTS; j++) {
          v[0] = joints[j * 3] + tx; v[1] = joints[j * 3 + 1] + ty; v[2] = joints[j * 3 + 2] + tz;
          mulVec3(cf.rotation, 0, v, 0, w, 0);
          const jo = row * POSE_DIM + j * 3;
          out.joints[jo] = w[0] + cf.origin[0];
          out.joints[jo + 1] = w[1];
          out.joints[jo + 2] = w[2] + cf.origin[2];
          mul3(cf.rotation, 0, rots, j * 9, worldRot, 0);
          matrixToQuaternion(worldRot, 0, out.quaternions, (row * NUM_JOINTS + j) * 4);
          if (j === 0) {
            matrixToAxisAngle(worldRot, 0, aa, 0);
            out.worldPose.set(aa, row * POSE_DIM);
          }
        }
        out.worldPose.set(pose.subarray(row * POSE_DIM + 3, (row + 1) * POSE_DIM), row * POSE_DIM + 3);
        // FK(worldPose) puts the root at its rest position J0: translation = R (J0 + t) + origin - J0.
        v[0] = rest[0] + tx; v[1] = rest[1] + ty; v[2] = rest[2] + tz;
        mulVec3(cf.rotation, 0, v, 0, w, 0);
        out.translation[row * 3] = w[0] + cf.origin[0] - rest[0];
        out.translation[row * 3 + 1] = w[1] - rest[1];
        out.translation[row * 3 + 2] = w[2] + cf.origin[2] - rest[2];
      }
      const S = out.sampleCount;
      if (S >= 2) spread(out.joints, (i * M + out.sampleStart) * POSE_DIM, S, out.uncertainty, i * NUM_JOINTS);
    }
  }

  private fitMain(fit: NonNullable<SolveRequest['fit']>, cond: Condition, betas: Float64Array, mu: Float32Array, logSigma: Float32Array, z0: Float32Array, warm?: LatentFitWarmStart): Promise<LatentFitResult> {
    const frames = Array.from({ length: cond.batch }, (_, i) => {
      const rest = new Float64Array(POSE_DIM);
      restJointsFor(this.skeleton, betas, i * NUM_BETAS, rest);
      const region = { mu: mu.subarray(i * POSE_DIM, (i + 1) * POSE_DIM), logSigma: logSigma.subarray(i * POSE_DIM, (i + 1) * POSE_DIM) };
      return { observation: cond.observation.subarray(i * 27, (i + 1) * 27), handVisible: cond.handVisible.subarray(i * 2, i * 2 + 2), rest, region };
    });
    const decode = (zz: Float32Array, rows: number) => this.models.decode(zz, repeatCondition(cond, rows));
    return fitLatent(decode, this.skeleton.parents, frames, z0, fit.options, warm);
  }
}

/** How a request's latents are laid out: `perFrame` rows per frame, the samples from `sampleStart`. */
interface RowLayout {
  readonly perFrame: number;
  readonly sampleStart: number;
  readonly sampleCount: number;
}

/**
 * z = 0 without draws or a latent fit reads nothing of N(mu_H, Sigma_H): the LRA, most of a batch's cost
 * (a transformer per frame), is skipped, and the frames report no latent region.
 */
export function needsLatentRegion(req: Pick<SolveRequest, 'latent' | 'samples' | 'fit'>): boolean {
  return req.latent !== 'zero' || req.samples > 0 || req.fit !== undefined;
}

function rowLayout(req: SolveRequest): RowLayout {
  // With 'sample' the main row is the first draw; otherwise it is mu_H (or z = 0) and the draws follow.
  const sampled = req.latent === 'sample';
  const K = req.samples;
  const perFrame = sampled ? Math.max(K, 1) : 1 + K;
  return { perFrame, sampleStart: sampled ? 0 : 1, sampleCount: sampled ? perFrame : K };
}

/** Each frame's main row and its fit, as the batch reports them. */
interface MainRows {
  readonly fit: LatentFitResult | null;
  readonly mainZ: Float32Array;
  readonly fitted: Uint8Array;
  readonly fitDamping: Float64Array;
  readonly fitJacobian: Float64Array;
  readonly fitJacobianAge: Int16Array;
  readonly fitEnergy: Float64Array;
}

/**
 * Every row's latent, main row first: mu_H (or 0 for `'zero'`), then draws mu_H + Sigma_H * eps with
 * eps from the request's noise, else from its seed.
 */
function drawLatents(req: SolveRequest, mu: Float32Array, logSigma: Float32Array, n: number, rows: RowLayout): Float32Array {
  const M = rows.perFrame;
  const rng = new NormalRng(req.seed);
  const noise = req.noise;
  let ni = 0;
  const z = new Float32Array(n * M * POSE_DIM);
  for (let i = 0; i < n; i++) {
    for (let r = 0; r < M; r++) {
      const zo = (i * M + r) * POSE_DIM;
      const draw = r >= rows.sampleStart;
      if (!draw && req.latent === 'zero') continue;
      for (let k = 0; k < POSE_DIM; k++) {
        const m = mu[i * POSE_DIM + k];
        const eps = draw ? (noise ? noise[ni++] : rng.normal()) : 0;
        z[zo + k] = draw ? m + sigmaFromLog(logSigma[i * POSE_DIM + k]) * eps : m;
      }
    }
  }
  return z;
}

function bit(flag: OodFlag): number {
  return 1 << OOD_FLAGS.indexOf(flag);
}

function oodFlags(frames: Float64Array, fo: number, betas: Float64Array, bo: number): number {
  let f = 0;
  const hx = frames[fo + 1], hy = frames[fo + 2], hz = frames[fo + 3];
  for (const [d, name] of [[1, 'leftHandFar'], [2, 'rightHandFar']] as const) {
    const b = fo + d * DEVICE_STRIDE;
    if (frames[b] > 0 && Math.hypot(frames[b + 1] - hx, frames[b + 2] - hy, frames[b + 3] - hz) > OOD_LIMITS.handDistance) f |= bit(name);
  }
  if (hy < OOD_LIMITS.headHeight[0] || hy > OOD_LIMITS.headHeight[1]) f |= bit('headHeight');
  // Head's local +Y (up) in world: the middle column of its rotation.
  if (frames[fo + 4 + 4] < 0) f |= bit('headUpsideDown');
  for (let b = 0; b < NUM_BETAS; b++) if (Math.abs(betas[bo + b]) > OOD_LIMITS.betas) f |= bit('betas');
  return f;
}

function repeatCondition(c: Condition, m: number): Condition {
  if (m === 1) return c;
  const rep = (a: Float32Array, w: number): Float32Array => {
    const out = new Float32Array(a.length * m);
    for (let i = 0; i < c.batch; i++) for (let r = 0; r < m; r++) out.set(a.subarray(i * w, (i + 1) * w), (i * m + r) * w);
    return out;
  };
  const temporal = c.temporal ? rep(c.temporal, c.temporal.length / c.batch) : undefined;
  return { batch: c.batch * m, observation: rep(c.observation, 27), betas: rep(c.betas, NUM_BETAS), handVisible: rep(c.handVisible, 2), temporal };
}

/** RMS distance of each joint from its mean over `s` consecutive rows of 66. */
function spread(joints: Float32Array, start: number, s: number, out: Float32Array, o: number): void {
  for (let j = 0; j < NUM_JOINTS; j++) {
    let mx = 0, my = 0, mz = 0;
    for (let r = 0; r < s; r++) {
      const k = start + r * POSE_DIM + j * 3;
      mx += joints[k]; my += joints[k + 1]; mz += joints[k + 2];
    }
    mx /= s; my /= s; mz /= s;
    let acc = 0;
    for (let r = 0; r < s; r++) {
      const k = start + r * POSE_DIM + j * 3;
      acc += (joints[k] - mx) ** 2 + (joints[k + 1] - my) ** 2 + (joints[k + 2] - mz) ** 2;
    }
    out[o + j] = Math.sqrt(acc / s);
  }
}
