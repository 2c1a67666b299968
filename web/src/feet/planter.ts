// Planted feet on a solved stream: while a foot is in contact its ankle is held where it touched down
// (horizontally where it was, led a little along its motion, lowered so its sole is on the floor), the
// foot keeps the rotation it touched down with, and a two-bone leg IK keeps it there as the pelvis moves. The body lowers (a crouch)
// rather than stretch a planted leg, following what the legs need with a critically damped lag; near
// full extension the IK eases the leg's reach; a leg that would stretch further, or a foot whose contact
// ends, is let go over a short eased blend; every sole point stays above the floor. Mirrored by
// export/flag_avatar/feet/plant.py (tests/fixtures/feet-plant.json).
import { forwardKinematics, restJointsFor, type SkeletonData } from '../body/kinematics.js';
import { NUM_JOINTS, POSE_DIM } from '../body/skeleton.js';
import { solveTwoBone } from '../ik/two-bone.js';
import { quatConjugate, quatFromUnitVectors, quatMultiply, quatNormalize, quatRotate } from '../math/quat.js';
import { matrixToQuaternion, quaternionToAxisAngle } from '../math/rotations.js';
import { type ContactSource, type FootContacts, KinematicContacts } from './contacts.js';
import { FEET, FOOT_SIDES, type FootSide, SOLE_HEIGHTS } from './skeleton-feet.js';

export interface FeetOptions {
  /** World height of the floor, m (WebXR 'local-floor' puts it at 0). Default 0. */
  floorHeight?: number;
  /** Seconds over which a released foot blends back to the model's. Default 0.15. */
  releaseTime?: number;
  /** How far the body may lower to keep a planted leg within its length, m. Default 0.15. */
  maxPelvisDrop?: number;
  /** Share of a leg's length (hip-knee + knee-ankle) a planted leg may reach. Default 0.995. */
  stretchLimit?: number;
  /**
   * A planted foot is let go once the model's ankle is further than this from it horizontally, m: the
   * body has moved on, and holding the foot longer would pull the leg away from the model's. Default 0.15.
   */
  maxSlip?: number;
  /**
   * Time constant of the crouch, s: the body lowers and rises toward what the planted legs need on a
   * critically damped curve, so no frame jumps in height (every joint would carry it). 0: at once. Default 0.15.
   */
  dropTime?: number;
  /**
   * Share of a leg's length beyond which the leg IK eases its reach toward the full length instead of
   * straightening at once: near full extension a knee swings far for a millimetre of hip motion. 1: off. Default 0.97.
   */
  softReach?: number;
  /** A foot plants when its contact probability reaches this. Default 0.4. */
  contactOn?: number;
  /** ... and is released when it falls below this one. Default 0.3. */
  contactOff?: number;
  /**
   * Seconds of the model ankle's horizontal motion a foot is held ahead of where it is shown as it touches
   * down: a decode lags the true foot into contact, so the foot lands further on than the frame it is first
   * called down shows. 0: where it is shown. Default 0.09.
   */
  touchdownLead?: number;
  /** A longer gap between frames (s) releases both feet. Default 0.5, as the smoothing's. */
  maxGap?: number;
  /** A head jump beyond this (m) between frames releases both feet. Default 0.5, as the smoothing's. */
  teleportDistance?: number;
}

export const FEET_DEFAULTS: Readonly<Required<FeetOptions>> = {
  floorHeight: 0,
  releaseTime: 0.15,
  maxPelvisDrop: 0.15,
  stretchLimit: 0.995,
  maxSlip: 0.15,
  dropTime: 0.15,
  softReach: 0.97,
  contactOn: 0.4,
  contactOff: 0.3,
  touchdownLead: 0.09,
  maxGap: 0.5,
  teleportDistance: 0.5,
};

/** Why a planted foot was let go this frame. */
export type FootRelease = 'contact' | 'stretch' | 'slip' | 'gap' | 'teleport' | 'reset';

export interface FootReport {
  /** This frame's contact probability, as the source gave it. */
  readonly contact: number;
  /** The foot is held (planted) after this frame. */
  readonly planted: boolean;
  /** How much of the held position the foot took: 1 planted, falling to 0 over the release blend. */
  readonly weight: number;
  /** Set on the frame a planted foot is let go. */
  readonly released: FootRelease | null;
}

/** What planting did to a frame. */
export interface FeetReport {
  readonly left: FootReport;
  readonly right: FootReport;
  /** How far the body was lowered to keep the planted legs within their length, m (>= 0). */
  readonly pelvisDrop: number;
  /** How far the body was raised because a sole point stayed below the floor after the leg IK, m (>= 0; rare). */
  readonly floorLift: number;
  /** Why the stream restarted at this frame, releasing every foot; null when it continued. */
  readonly restart: 'gap' | 'teleport' | 'reset' | null;
}

/** A body as solve() returns it; the planter rewrites these arrays in place. */
export interface PlantBody {
  readonly pose: Float32Array;
  readonly worldPose: Float32Array;
  readonly translation: Float32Array;
  readonly joints: Float32Array;
  readonly quaternions: Float32Array;
}

/** One stream frame for the planter. */
export interface PlantFrame {
  /** Seconds on the stream's steady clock. */
  readonly time: number;
  /** World head position, for teleports. */
  readonly head: ArrayLike<number>;
  /** This frame's contacts; omitted: the planter's ContactSource estimates them. */
  readonly contacts?: FootContacts;
}

// Time constant (s) of the ankle velocity touchdownLead reads: a frame's own step at 30 Hz, a few frames' at
// 72-120 Hz, where one step is mostly noise.
const LEAD_VELOCITY_TIME = 0.03;

interface FootState {
  held: boolean;
  weight: number;
  readonly anchor: Float64Array;
  /** The held foot's world rotation (x, y, z, w). */
  readonly turn: Float64Array;
  /** The model ankle's smoothed horizontal velocity (x, z), and where it was last frame. */
  readonly velocity: Float64Array;
  readonly lastAnkle: Float64Array;
}

/** The per-stream state of planting: what each foot holds, and the last frame's time and head. */
export class FootPlanter {
  readonly options: Readonly<Required<FeetOptions>>;
  readonly source: ContactSource;
  private readonly feet: Record<FootSide, FootState> = { left: footState(), right: footState() };
  private lastTime: number | null = null;
  private readonly lastHead = new Float64Array(3);
  private drop = 0;
  private dropSpeed = 0;
  private pendingReset = false;
  // Scratch, reused frame to frame.
  private readonly rest = new Float64Array(POSE_DIM);
  private readonly j = new Float64Array(POSE_DIM);
  private readonly rots = new Float64Array(NUM_JOINTS * 9);
  private readonly q = new Float64Array(NUM_JOINTS * 4);

  constructor(options: FeetOptions = {}, source: ContactSource = new KinematicContacts()) {
    this.options = { ...FEET_DEFAULTS, ...options };
    this.source = source;
  }

  /** Lets go of both feet at the next frame, which starts afresh (and reports `restart: 'reset'`). */
  reset(): void {
    this.lastTime = null;
    this.pendingReset = true;
    this.source.reset();
  }

  /** Plants the feet of one stream frame's body, in place. */
  plant(skeleton: SkeletonData, betas: ArrayLike<number>, body: PlantBody, frame: PlantFrame): FeetReport {
    const o = this.options;
    const floor = o.floorHeight;
    let restart: FeetReport['restart'] = this.pendingReset ? 'reset' : null;
    let dt = 0;
    if (this.lastTime !== null) {
      dt = frame.time - this.lastTime;
      const moved = Math.hypot(frame.head[0] - this.lastHead[0], frame.head[1] - this.lastHead[1], frame.head[2] - this.lastHead[2]);
      if (!(dt > 0) || dt > o.maxGap) restart = 'gap';
      else if (moved > o.teleportDistance) restart = 'teleport';
    }
    const released: Record<FootSide, FootRelease | null> = { left: null, right: null };
    if (restart !== null) {
      for (const side of FOOT_SIDES) {
        if (this.feet[side].held) released[side] = restart;
        this.release(side);
      }
      dt = 0;
      this.drop = 0;
      this.dropSpeed = 0;
    }
    this.pendingReset = false;
    this.lastTime = frame.time;
    this.lastHead.set([frame.head[0], frame.head[1], frame.head[2]]);

    const contacts = frame.contacts ?? this.source.estimate({ joints: body.joints, time: frame.time, floor, restart: restart !== null });
    const rest = this.rest, J = this.j, rots = this.rots;
    restJointsFor(skeleton, betas, 0, rest);
    forwardKinematics(skeleton.parents, rest, body.worldPose, 0, J, rots);
    const t = [body.translation[0], body.translation[1], body.translation[2]];
    const world = (k: number, i: number): number => J[k * 3 + i] + t[i];
    for (let k = 0; k < NUM_JOINTS; k++) matrixToQuaternion(rots, k * 9, this.q, k * 4);
    // The foot joint's height over the ankle's with the foot turned by q (the model's, or the held one).
    const toeRise = (side: FootSide, q: ArrayLike<number>): number => {
      const { ankle, foot } = FEET[side];
      const bone = [rest[foot * 3] - rest[ankle * 3], rest[foot * 3 + 1] - rest[ankle * 3 + 1], rest[foot * 3 + 2] - rest[ankle * 3 + 2]];
      quatRotate(q, 0, bone, 0, bone, 0);
      return bone[1];
    };

    // Each leg's reach (stretchLimit of hip-knee + knee-ankle), and each model ankle's smoothed horizontal velocity.
    const reach = { left: 0, right: 0 };
    const k = dt > 0 ? 1 - Math.exp(-dt / LEAD_VELOCITY_TIME) : 0;
    for (const side of FOOT_SIDES) {
      const f = this.feet[side];
      const { hip, knee, ankle } = FEET[side];
      reach[side] = o.stretchLimit * (dist(rest, hip, rest, knee) + dist(rest, knee, rest, ankle));
      for (const [c, axis] of [[0, 0], [1, 2]] as const) {
        const x = world(ankle, axis);
        f.velocity[c] = dt > 0 ? f.velocity[c] + k * ((x - f.lastAnkle[c]) / dt - f.velocity[c]) : 0;
        f.lastAnkle[c] = x;
      }
    }

    // Touch down and lift off, with hysteresis on the probability.
    for (const side of FOOT_SIDES) {
      const f = this.feet[side];
      const p = contacts[side];
      const down = f.held ? p >= o.contactOff : p >= o.contactOn;
      if (down && !f.held) {
        const { ankle } = FEET[side];
        // From where the foot is shown now (mid-release too), lowered until its lowest sole point is on the
        // floor, and led along the model ankle's motion.
        const w = ease(f.weight);
        const a = [0, 1, 2].map((i) => world(ankle, i) + w * (f.anchor[i] - world(ankle, i)));
        nlerp(this.q, ankle * 4, f.turn, w, f.turn);
        const low = Math.min(a[1] - SOLE_HEIGHTS.ankle, a[1] + toeRise(side, f.turn) - SOLE_HEIGHTS.foot);
        a[1] -= low - floor;
        const { hip } = FEET[side];
        const lx = o.touchdownLead * f.velocity[0], lz = o.touchdownLead * f.velocity[1];
        const share = leadShare(a, lx, lz, [world(hip, 0), world(hip, 1) - this.drop, world(hip, 2)], reach[side]);
        f.anchor.set([a[0] + share * lx, a[1], a[2] + share * lz]);
        f.held = true;
      } else if (!down && f.held) {
        f.held = false;
        released[side] = 'contact';
      }
    }

    // The body lowers as far as the planted legs need, up to maxPelvisDrop; a leg that needs more is let
    // go, and so is a foot the model's has moved more than maxSlip away from.
    let needMost = 0;
    for (const side of FOOT_SIDES) {
      const f = this.feet[side];
      if (!f.held) continue;
      const { hip, ankle } = FEET[side];
      const dx = world(hip, 0) - f.anchor[0], dy = world(hip, 1) - f.anchor[1], dz = world(hip, 2) - f.anchor[2];
      const r = Math.hypot(dx, dz);
      const need = r < reach[side] ? Math.max(0, dy - Math.sqrt(reach[side] * reach[side] - r * r)) : Infinity;
      const slip = Math.hypot(world(ankle, 0) - f.anchor[0], world(ankle, 2) - f.anchor[2]);
      if (need > o.maxPelvisDrop || slip > o.maxSlip) {
        f.held = false;
        released[side] = need > o.maxPelvisDrop ? 'stretch' : 'slip';
      } else needMost = Math.max(needMost, need);
    }
    for (const side of FOOT_SIDES) {
      const f = this.feet[side];
      f.weight = f.held ? 1 : o.releaseTime > 0 ? Math.max(0, f.weight - dt / o.releaseTime) : 0;
    }
    [this.drop, this.dropSpeed] = follow(this.drop, this.dropSpeed, needMost, dt, o.dropTime);
    const drop = this.drop;
    t[1] -= drop;

    // Leg IK onto each foot's goal: the held ankle and foot rotation (blended while released), lifted above the floor.
    const footQ = new Float64Array(4);
    for (const side of FOOT_SIDES) {
      const f = this.feet[side];
      const { hip, knee, ankle } = FEET[side];
      const w = ease(f.weight);
      const A = [world(ankle, 0), world(ankle, 1), world(ankle, 2)];
      const goal = A.map((v, i) => v + w * (f.anchor[i] - v));
      nlerp(this.q, ankle * 4, f.turn, w, footQ);
      const low = Math.min(goal[1] - SOLE_HEIGHTS.ankle, goal[1] + toeRise(side, footQ) - SOLE_HEIGHTS.foot);
      if (low < floor) goal[1] += floor - low;
      if (w === 0 && Math.hypot(goal[0] - A[0], goal[1] - A[1], goal[2] - A[2]) < 1e-9) continue;
      const H = [world(hip, 0), world(hip, 1), world(hip, 2)];
      const K = [world(knee, 0), world(knee, 1), world(knee, 2)];
      // A straight leg has no bend plane of its own: the knee bends forward, the pelvis's +z.
      const pole = [0, 0, 0];
      quatRotate(this.q, 0, [0, 0, 1], 0, pole, 0);
      easeGoal(H, goal, dist(J, hip, J, knee) + dist(J, knee, J, ankle), o.softReach);
      const sol = solveTwoBone(H, K, A, goal, pole);
      const dH = new Float64Array(4), dK = new Float64Array(4), qh = new Float64Array(4), qk = new Float64Array(4);
      quatFromUnitVectors(unit(sub(K, H)), unit(sub(sol.elbow, H)), dH, 0);
      const shin = [0, 0, 0];
      quatRotate(dH, 0, unit(sub(A, K)), 0, shin, 0);
      quatFromUnitVectors(shin, unit(sub(sol.wrist, sol.elbow)), dK, 0);
      quatMultiply(dH, 0, this.q, hip * 4, qh, 0);
      quatMultiply(dH, 0, this.q, knee * 4, qk, 0);
      quatMultiply(dK, 0, qk, 0, qk, 0);
      // The foot takes its world rotation: the ankle's local rotation absorbs the leg's turn.
      setLocal(body, hip, this.q, skeleton.parents[hip] * 4, qh, 0);
      setLocal(body, knee, qh, 0, qk, 0);
      setLocal(body, ankle, qk, 0, footQ, 0);
    }

    forwardKinematics(skeleton.parents, rest, body.worldPose, 0, J, rots);
    // Last resort, where a leg could not fold enough to lift its foot: raise the body.
    let lift = 0;
    for (const side of FOOT_SIDES) {
      const { ankle, foot } = FEET[side];
      const low = Math.min(J[ankle * 3 + 1] - SOLE_HEIGHTS.ankle, J[foot * 3 + 1] - SOLE_HEIGHTS.foot) + t[1];
      lift = Math.max(lift, floor - low);
    }
    const floorLift = lift > 1e-6 ? lift : 0;
    t[1] += floorLift;
    body.translation.set(t);
    for (let k = 0; k < NUM_JOINTS; k++) {
      for (let i = 0; i < 3; i++) body.joints[k * 3 + i] = J[k * 3 + i] + t[i];
      matrixToQuaternion(rots, k * 9, body.quaternions, k * 4);
    }
    const report = (side: FootSide): FootReport => ({ contact: contacts[side], planted: this.feet[side].held, weight: this.feet[side].weight, released: released[side] });
    return { left: report('left'), right: report('right'), pelvisDrop: drop, floorLift, restart };
  }

  private release(side: FootSide): void {
    const f = this.feet[side];
    f.held = false;
    f.weight = 0;
  }
}

function footState(): FootState {
  return { held: false, weight: 0, anchor: new Float64Array(3), turn: Float64Array.of(0, 0, 0, 1), velocity: new Float64Array(2), lastAnkle: new Float64Array(2) };
}

/**
 * How much of the horizontal lead (lx, lz) a touching-down foot at `anchor` takes: all of it, or as much as
 * keeps it within `reach` of the hip (lowered by the crouch so far), none where it is already beyond. A lead
 * the leg cannot reach would wait on the crouch, and the foot would slide meanwhile.
 */
function leadShare(anchor: number[], lx: number, lz: number, hip: number[], reach: number): number {
  const dx = anchor[0] - hip[0], dy = anchor[1] - hip[1], dz = anchor[2] - hip[2];
  const far = dx * dx + dy * dy + dz * dz - reach * reach;
  const ll = lx * lx + lz * lz;
  if (!(ll > 0)) return 1;
  if (far >= 0) return 0;
  const dl = dx * lx + dz * lz;
  return Math.min(1, (-dl + Math.sqrt(dl * dl - ll * far)) / ll);
}

/** [x, its speed] a step dt further on a critically damped approach to `target` (time constant `time`; at once where either is 0). */
function follow(x: number, v: number, target: number, dt: number, time: number): [number, number] {
  if (!(dt > 0) || !(time > 0)) return [target, 0];
  const w = 2 / time;
  const k = w * dt;
  const decay = 1 / (1 + k + 0.48 * k * k + 0.235 * k * k * k); // exp(-k), as the usual smooth-damp step
  const change = x - target;
  const step = (v + w * change) * dt;
  return [target + (change + step) * decay, (v - w * step) * decay];
}

/** Draws `goal` in (in place) so a leg of `length` from `hip` reaches beyond soft * length ever more slowly toward its full length. */
function easeGoal(hip: number[], goal: number[], length: number, soft: number): void {
  if (!(soft < 1)) return;
  const v = sub(goal, hip);
  const d = Math.hypot(v[0], v[1], v[2]);
  const start = soft * length;
  if (!(d > start)) return;
  const room = length - start;
  const eased = start + room * (1 - Math.exp(-(d - start) / room));
  for (let i = 0; i < 3; i++) goal[i] = hip[i] + (v[i] * eased) / d;
}

/** The blend's share of the held position at weight w in [0, 1] (smoothstep: no jump in speed at either end of a release). */
function ease(w: number): number {
  return w * w * (3 - 2 * w);
}

/** out = the unit quaternion a share s of the way from a (at ao) to b, the short way (normalised lerp). `out` may alias b. */
function nlerp(a: ArrayLike<number>, ao: number, b: ArrayLike<number>, s: number, out: Float64Array): void {
  const sign = a[ao] * b[0] + a[ao + 1] * b[1] + a[ao + 2] * b[2] + a[ao + 3] * b[3] < 0 ? -1 : 1;
  for (let i = 0; i < 4; i++) out[i] = (1 - s) * a[ao + i] + s * sign * b[i];
  quatNormalize(out, 0);
}

const scratchQ = new Float64Array(4);
const scratchAA = new Float64Array(3);

/** Writes joint `k`'s local rotation inv(parent) * global into both poses (below the root they agree). */
function setLocal(body: PlantBody, k: number, parent: ArrayLike<number>, po: number, global: ArrayLike<number>, go: number): void {
  quatConjugate(parent, po, scratchQ, 0);
  quatMultiply(scratchQ, 0, global, go, scratchQ, 0);
  quaternionToAxisAngle(scratchQ, 0, scratchAA, 0);
  for (let i = 0; i < 3; i++) {
    body.worldPose[k * 3 + i] = scratchAA[i];
    body.pose[k * 3 + i] = scratchAA[i];
  }
}

function dist(p: ArrayLike<number>, i: number, q: ArrayLike<number>, k: number): number {
  return Math.hypot(p[i * 3] - q[k * 3], p[i * 3 + 1] - q[k * 3 + 1], p[i * 3 + 2] - q[k * 3 + 2]);
}

function sub(p: ArrayLike<number>, q: ArrayLike<number>): number[] {
  return [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
}

function unit(v: number[]): number[] {
  const n = Math.hypot(v[0], v[1], v[2]) || 1;
  return [v[0] / n, v[1] / n, v[2] / n];
}
