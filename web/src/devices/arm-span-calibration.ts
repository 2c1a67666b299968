// Arm span calibration: the distance between the wrists while the wearer holds a T-pose, and the body shape
// of a standing height and an arm span together. The height alone fixes betas[0]; the span says how long
// the arms are for that height, which the height cannot. Mirrored by export/flag_avatar/device/calibration.py
// (tests/fixtures/device.json).
import type { BodyModel, BodyState } from '../body/model.js';
import { LEFT_WRIST_JOINT as LW, NUM_BETAS, RIGHT_WRIST_JOINT as RW } from '../body/skeleton.js';
import { describe, FlagInputError } from '../errors/index.js';
import { MAX_COORDINATE, readVec3, type Vec3Like } from '../input/index.js';
import { checkBetas, mapping, MAX_HEIGHT_BETA } from './height-calibration.js';
import { calibrationSeconds, TimedMedian } from './timed-median.js';

/**
 * How far the two measurements miss, m (normal errors): the height from the standing viewer
 * (HeightCalibration) and the span from a held T-pose (ArmSpanCalibration), robust spreads over each model
 * set's training clips in the device simulation (`python -m flag_avatar.device calibration-errors`). The
 * height's differs by set as STANDING_EYE_RISES does: `default` for the 'default' and 'temporal' sets,
 * `commercial` for 'commercial' and 'commercial-temporal' (their bodies stand less alike).
 */
export const HEIGHT_SIGMAS = { default: 0.019, commercial: 0.054 } as const;
/** The default set's HEIGHT_SIGMAS, betasForHeightAndArmSpan's default. */
export const HEIGHT_SIGMA = HEIGHT_SIGMAS.default;
export const ARM_SPAN_SIGMA = 0.024;

interface SpanBasis {
  readonly state: BodyState;
  /** The wrists' difference at betas 0 (3) and per unit of each beta (NUM_BETAS x 3). */
  readonly d0: Float64Array;
  readonly dirs: Float64Array;
}
const bases = new WeakMap<BodyModel, SpanBasis>();

function basis(body: BodyModel): SpanBasis {
  const known = bases.get(body);
  if (known) return known;
  const state = body.createState();
  const diff = (betas: Float32Array, out: Float64Array, at: number): void => {
    const j = body.restJoints(betas, state);
    for (let c = 0; c < 3; c++) out[at + c] = j[LW * 3 + c] - j[RW * 3 + c];
  };
  const d0 = new Float64Array(3);
  const dirs = new Float64Array(NUM_BETAS * 3);
  const betas = new Float32Array(NUM_BETAS);
  diff(betas, d0, 0);
  for (let i = 0; i < NUM_BETAS; i++) {
    betas.fill(0);
    betas[i] = 1;
    diff(betas, dirs, i * 3);
    for (let c = 0; c < 3; c++) dirs[i * 3 + c] -= d0[c];
  }
  const made = { state, d0, dirs };
  bases.set(body, made);
  return made;
}

/** The rest-pose (T-pose) distance between the wrist joints of a body of `betas`, m. */
export function armSpan(body: BodyModel, betas: ArrayLike<number>): number {
  checkBetas(betas);
  const j = body.restJoints(betas, basis(body).state);
  return Math.hypot(j[LW * 3] - j[RW * 3], j[LW * 3 + 1] - j[RW * 3 + 1], j[LW * 3 + 2] - j[RW * 3 + 2]);
}

function checkLength(value: number, field: string, what: string): void {
  if (typeof value !== 'number' || !(value > 0.3 && value < 3)) throw new FlagInputError(field, `expected ${what} in metres (0.3, 3), got ${describe(value)}`);
}

function checkSigma(value: number, field: string): void {
  if (typeof value !== 'number' || !(value > 0 && value < 1)) throw new FlagInputError(field, `expected a positive error in metres below 1, got ${describe(value)}`);
}

export interface BodyMeasurementErrors {
  /** The height's error, m: HEIGHT_SIGMAS[set]. Default HEIGHT_SIGMA (the default set's). */
  readonly heightSigma?: number;
  /** The arm span's error, m. Default ARM_SPAN_SIGMA. */
  readonly armSpanSigma?: number;
}

/**
 * Betas of a standing height and a T-pose arm span (m, e.g. a HeightCalibration's and an
 * ArmSpanCalibration's): the most likely body under the shape space's unit normal prior, each measurement
 * with its normal error. Heights are linear in the betas and the span nearly so: four Gauss-Newton steps,
 * each a rank-2 update of the prior. Each beta within +-MAX_HEIGHT_BETA.
 */
export function betasForHeightAndArmSpan(body: BodyModel, height: number, span: number, errors: BodyMeasurementErrors = {}): Float32Array {
  checkLength(height, 'height', 'a standing height');
  checkLength(span, 'armSpan', 'an arm span');
  if (typeof errors !== 'object' || errors === null) throw new FlagInputError('errors', `expected an object, got ${describe(errors)}`);
  const sh = errors.heightSigma ?? HEIGHT_SIGMA;
  const ss = errors.armSpanSigma ?? ARM_SPAN_SIGMA;
  checkSigma(sh, 'errors.heightSigma');
  checkSigma(ss, 'errors.armSpanSigma');
  const m = mapping(body);
  const { d0, dirs } = basis(body);
  const b = new Float64Array(NUM_BETAS);
  const u0 = new Float64Array(NUM_BETAS); // the height's row, scaled by its error
  const u1 = new Float64Array(NUM_BETAS); // the span's gradient, scaled by its error
  for (let i = 0; i < NUM_BETAS; i++) u0[i] = m.coef[i] / sh;
  const diff = new Float64Array(3);
  for (let step = 0; step < 4; step++) {
    for (let c = 0; c < 3; c++) {
      let v = d0[c];
      for (let i = 0; i < NUM_BETAS; i++) v += dirs[i * 3 + c] * b[i];
      diff[c] = v;
    }
    const s = Math.hypot(diff[0], diff[1], diff[2]);
    let gb = 0;
    for (let i = 0; i < NUM_BETAS; i++) {
      const g = (dirs[i * 3] * diff[0] + dirs[i * 3 + 1] * diff[1] + dirs[i * 3 + 2] * diff[2]) / s;
      u1[i] = g / ss;
      gb += g * b[i];
    }
    const r0 = (height - m.h0) / sh;
    const r1 = (span - s + gb) / ss;
    // b = y - U (I + U'U)^-1 U'y with y = U r: the prior's unit covariance updated by both rows.
    const y = new Float64Array(NUM_BETAS);
    let a00 = 1, a01 = 0, a11 = 1, t0 = 0, t1 = 0;
    for (let i = 0; i < NUM_BETAS; i++) y[i] = u0[i] * r0 + u1[i] * r1;
    for (let i = 0; i < NUM_BETAS; i++) {
      a00 += u0[i] * u0[i];
      a01 += u0[i] * u1[i];
      a11 += u1[i] * u1[i];
      t0 += u0[i] * y[i];
      t1 += u1[i] * y[i];
    }
    const det = a00 * a11 - a01 * a01;
    const w0 = (a11 * t0 - a01 * t1) / det;
    const w1 = (a00 * t1 - a01 * t0) / det;
    for (let i = 0; i < NUM_BETAS; i++) b[i] = y[i] - u0[i] * w0 - u1[i] * w1;
  }
  const out = new Float32Array(NUM_BETAS);
  for (let i = 0; i < NUM_BETAS; i++) out[i] = Math.max(-MAX_HEIGHT_BETA, Math.min(MAX_HEIGHT_BETA, b[i]));
  return out;
}

export interface ArmSpanCalibrationOptions {
  /** Seconds of wrist pairs to collect. Default 2. */
  readonly seconds?: number;
}

export interface ArmSpanEstimate {
  /** The median distance between the wrists, m: the T-pose arm span. */
  readonly armSpan: number;
  /** Wrist pairs it came from. */
  readonly samples: number;
}

/**
 * Collects the distance between the two wrists for `seconds` while the wearer holds a T-pose (ask them
 * to: arms straight out to the sides at shoulder height), then gives the arm span: `add()` each frame's
 * wrist positions (e.g. an XrTrackingFrame's `input.leftHand.position` and `input.rightHand.position`,
 * the grip offsets applied) until it returns an estimate. Frames with a hand missing are skipped by the
 * caller; the median ignores a dropped arm.
 */
export class ArmSpanCalibration {
  private readonly spans: TimedMedian;
  private result: ArmSpanEstimate | null = null;
  private readonly left = new Float64Array(3);
  private readonly right = new Float64Array(3);

  constructor(options: ArmSpanCalibrationOptions = {}) {
    if (typeof options !== 'object' || options === null) throw new FlagInputError('options', `expected an object, got ${describe(options)}`);
    this.spans = new TimedMedian(calibrationSeconds(options.seconds));
  }

  /**
   * One frame: both wrists (m, any shared frame; [x, y, z] or {x, y, z} as tracking positions) at `time`
   * (ms). Returns the estimate once `seconds` have passed.
   */
  add(leftWrist: Vec3Like, rightWrist: Vec3Like, time: number): ArmSpanEstimate | null {
    const l = this.left, r = this.right;
    readVec3(leftWrist, 'leftWrist', l, MAX_COORDINATE);
    readVec3(rightWrist, 'rightWrist', r, MAX_COORDINATE);
    if (typeof time !== 'number' || !Number.isFinite(time)) throw new FlagInputError('time', `expected a finite number of milliseconds, got ${describe(time)}`);
    if (this.result) return this.result;
    const span = Math.hypot(l[0] - r[0], l[1] - r[1], l[2] - r[2]);
    if (this.spans.add(span, time)) this.result = this.estimate();
    return this.result;
  }

  /** The estimate from what was collected so far (null before the first frame). */
  estimate(): ArmSpanEstimate | null {
    const armSpan = this.spans.median();
    return armSpan === null ? null : { armSpan, samples: this.spans.count };
  }

  /** True once `seconds` of wrist pairs were collected. */
  get ready(): boolean {
    return this.result !== null;
  }

  /** Starts over (the wearer holds the T-pose again). */
  reset(): void {
    this.spans.reset();
    this.result = null;
  }
}
