// The demo's only door to the library: the solver (FlagAvatar, inference in a worker) and the body mesh
// (BodyModel, CPU skinning). Everything else in web/demo talks to the small interfaces below.
import { betasForHeight, betasForHeightAndArmSpan, bodyHeight, FEET, FlagAvatar, heightForHead, heightRange, MODEL_FOLDERS, type ModelChoice, type TrackingInput } from '../src/index.js';
import { BodyModel, type BodyState, JOINT_PARENTS, readBodyAsset } from '../src/body/index.js';
import type { BodyTopology } from './body-view.js';
import { type LatentChoice, SHAPE_SLIDERS } from './settings.js';
import type { TrackerPose } from './targets.js';

export const NUM_JOINTS = 22;
export const NUM_BETAS = 10;
const IDLE_HOLD_S = 600;

export type HandInput = TrackerPose | { tracked: false };
export interface SolveInput {
  head: TrackerPose;
  leftHand: HandInput;
  rightHand: HandInput;
}

/** One decoded body in the world frame. */
export interface BodyPose {
  /** 22 x 3 local axis-angle, root orientation in the world frame. */
  worldPose: Float32Array;
  /** Root translation: FK(betas, worldPose) + translation = joints. */
  translation: Float32Array;
  /** 22 x 3 world joint positions. */
  joints: Float32Array;
}

/** One foot after planting: held on the floor or free, and the contact probability that decided it. */
export interface FootState {
  planted: boolean;
  contact: number;
  /** Where the drawn ankle and ball of the foot are, world. */
  ankle: [number, number, number];
  ball: [number, number, number];
}

export interface PlantedFeet {
  left: FootState;
  right: FootState;
  /** How far the body was lowered to keep the held legs within their length (the head with it), m. */
  crouch: number;
}

export interface SolveOutput extends BodyPose {
  /** The model's body before smoothing and the wrist IK. */
  model: BodyPose;
  betas: Float32Array;
  /** Per-joint RMS spread over the samples (metres), null with fewer than two. */
  uncertainty: Float32Array | null;
  samples: BodyPose[];
  /** Time the solve took where it ran (in the worker), without the round trip, ms. */
  computeMs: number;
  /** With planted feet: each foot's state; null when the feet are the model's. */
  feet: PlantedFeet | null;
  /** A released foot is still blending back to the model's: solving again finishes the blend. */
  blending: boolean;
}

export interface DemoBody extends BodyTopology {
  readonly parents: readonly number[];
  /** T-pose joints (22 x 3) of `betas`, feet on the floor, facing +Z. */
  restJoints(betas: ArrayLike<number>): Float32Array;
  /** Skins `pose` into `out` (V x 3), adding the root translation; unit normals into `normals` if given. */
  skin(betas: ArrayLike<number>, pose: BodyPose, out: Float32Array, normals?: Float32Array): void;
  /** Forward kinematics without translation: joints (22 x 3) and global rotations (22 row-major 3x3), copies. */
  fk(betas: ArrayLike<number>, worldPose: ArrayLike<number>): { joints: Float64Array; rotations: Float64Array };
  /** The library's height calibration on this body (null without a height mapping). */
  readonly height: {
    /** Betas of a standing height, the other sliders as betas[1..]. */
    betas(height: number, shape: readonly number[]): Float32Array;
    /** The standing height whose rest head joint is at `headY` (a headset's head joint while standing straight). */
    forHead(headY: number, shape: readonly number[]): number;
    /** Height and shape sliders of a standing head height and a T-pose arm span (m): the library's betasForHeightAndArmSpan. */
    forHeadAndArmSpan(headY: number, span: number): { height: number; shape: number[] };
    /** The heights the betas reach, in whole centimetres (the slider's steps). */
    readonly range: [number, number];
  } | null;
}

export interface DemoBackend {
  readonly body: DemoBody;
  readonly usesWorker: boolean;
  readonly modelVersion: string;
  /** Resolves null when a newer request superseded this one (the library's latest-wins queue). */
  solve(
    input: SolveInput,
    options: { latent: LatentChoice; samples: number; betas: ArrayLike<number>; ik: boolean; smooth: boolean; plantFeet: boolean },
  ): Promise<SolveOutput | null>;
  /** Starts the stream afresh (the smoothing and the planted feet). */
  reset(): void;
  dispose(): Promise<void>;
}

/** The `?model=` of the page, or null when it names no shipped set. */
export function modelFromQuery(params: URLSearchParams): ModelChoice | null {
  const name = params.get('model') ?? 'default';
  return Object.hasOwn(MODEL_FOLDERS, name) ? (name as ModelChoice) : null;
}

/** `model` picks the weights (`?model=commercial|temporal` on the page); every set shares the body here. */
export async function createBackend(modelBaseUrl: string, model: ModelChoice = 'default'): Promise<DemoBackend> {
  const bodyUrl = new URL('body-web.bin', new URL(modelBaseUrl, location.href));
  const [avatar, bodyBytes] = await Promise.all([
    // The page solves only when a tracker moves, so a pause between drags is no tracking gap: the held
    // feet stay (a teleport of the head still lets them go).
    FlagAvatar.create({ modelBaseUrl, model, worker: true, body: 'web', feet: { maxGap: IDLE_HOLD_S } }),
    fetch(bodyUrl).then(async (r) => {
      if (!r.ok) throw new Error(`${bodyUrl.pathname}: HTTP ${r.status}`);
      return new Uint8Array(await r.arrayBuffer());
    }),
  ]);
  const body = createBody(bodyBytes, bodyUrl.pathname);
  return {
    body,
    usesWorker: avatar.usesWorker,
    modelVersion: avatar.manifest.modelVersion,
    async solve(input, options) {
      const tracking: TrackingInput = { head: input.head, leftHand: input.leftHand, rightHand: input.rightHand };
      const samples = options.latent === 'sample' ? Math.max(options.samples, 1) : options.samples;
      const r = await avatar.solve(tracking, {
        latent: options.latent,
        samples,
        betas: options.betas,
        fit: options.ik ? 'ik' : 'none',
        smooth: options.smooth,
        feet: options.plantFeet ? 'plant' : 'none',
      });
      if (r.status !== 'ok') return null;
      const foot = (side: 'left' | 'right'): FootState => {
        const at = (k: number): [number, number, number] => [r.joints[k * 3], r.joints[k * 3 + 1], r.joints[k * 3 + 2]];
        return { planted: r.feet?.[side].planted ?? false, contact: r.contacts?.[side] ?? 0, ankle: at(FEET[side].ankle), ball: at(FEET[side].foot) };
      };
      const feet = r.feet ? { left: foot('left'), right: foot('right'), crouch: r.feet.pelvisDrop } : null;
      const blending = r.feet !== null && [r.feet.left, r.feet.right].some((f) => !f.planted && f.weight > 0);
      // Copies: the result views share one buffer per batch, and we keep them past the next solve.
      const pose = (p: { worldPose: Float32Array; translation: Float32Array; joints: Float32Array }): BodyPose => ({
        worldPose: p.worldPose.slice(),
        translation: p.translation.slice(),
        joints: p.joints.slice(),
      });
      return {
        ...pose(r),
        model: pose(r.decoded),
        betas: r.betas.slice(),
        uncertainty: r.uncertainty ? r.uncertainty.slice() : null,
        samples: r.samples.map(pose),
        computeMs: r.computeMs,
        feet,
        blending,
      };
    },
    reset: () => avatar.reset(),
    dispose: () => avatar.dispose(),
  };
}

/** The heights the betas reach, rounded inward to whole centimetres (the height slider steps by 1 cm). */
function sliderRange([lo, hi]: [number, number]): [number, number] {
  return [Math.ceil(lo * 100) / 100, Math.floor(hi * 100) / 100];
}

function createBody(bytes: Uint8Array, source: string): DemoBody {
  const model = BodyModel.fromArrayBuffer(bytes, source);
  const asset = readBodyAsset(bytes, source);
  const V = model.numVertices;
  // Dense V x J skin weights for the uncertainty colours and the first-person head cut.
  const weights = new Float32Array(V * NUM_JOINTS);
  for (let v = 0; v < V; v++) {
    for (let k = 0; k < 4; k++) weights[v * NUM_JOINTS + asset.skinIndices[v * 4 + k]] += asset.skinWeights[v * 4 + k];
  }
  const state: BodyState = model.createState();
  const mapping = model.heightMapping;
  return {
    vertexCount: V,
    jointCount: NUM_JOINTS,
    index: model.faces,
    weights,
    parents: JOINT_PARENTS,
    height: mapping
      ? {
          betas: (h, shape) => betasForHeight(model, h, shape),
          forHead: (y, shape) => heightForHead(model, y, shape),
          forHeadAndArmSpan(y, span) {
            const betas = betasForHeightAndArmSpan(model, heightForHead(model, y), span);
            return { height: bodyHeight(model, betas), shape: Array.from(betas.subarray(1, 1 + SHAPE_SLIDERS)) };
          },
          range: sliderRange(heightRange(model)),
        }
      : null,
    restJoints(betas) {
      return Float32Array.from(model.restJoints(betas, state));
    },
    fk(betas, worldPose) {
      model.forwardKinematics(betas, worldPose, state);
      return { joints: state.joints.slice(), rotations: state.rotations.slice() };
    },
    skin(betas, pose, out, normals) {
      // The model's skinned normals are smooth across UV seams, unlike normals recomputed from triangles.
      model.forward(betas, pose.worldPose, state, { normals: normals !== undefined });
      if (normals) normals.set(state.normals);
      const src = state.vertices;
      const [tx, ty, tz] = pose.translation;
      for (let i = 0; i < V * 3; i += 3) {
        out[i] = src[i] + tx;
        out[i + 1] = src[i + 1] + ty;
        out[i + 2] = src[i + 2] + tz;
      }
    },
  };
}
