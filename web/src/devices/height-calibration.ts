// Height calibration: a person's standing height from the viewer's height while they stand straight, and
// the body shape of that height. Rest joints are linear in the betas and the shipped body's height is
// a linear function of them (the body file's header), so betas[0] carries the height and the others stay
// as given. Mirrored by export/flag_avatar/device/calibration.py (tests/fixtures/device.json).
import { BodyInputError } from '../body/errors.js';
import type { BodyModel, BodyState } from '../body/model.js';
import { HEAD_JOINT as HEAD, NUM_BETAS } from '../body/skeleton.js';
import { describe, FlagInputError } from '../errors/index.js';
import { calibrationSeconds, TimedMedian } from './timed-median.js';
import { VIEWER_REFERENCE_HEIGHT, VIEWER_TO_HEAD } from './viewer-offset.js';

/**
 * How much higher than the shipped body's rest pose has them each model set's training bodies hold their
 * eyes while they stand straight, m at VIEWER_REFERENCE_HEIGHT and scaled with the height: the median over
 * the set's training clips of the standing viewer height less the rest eyes of the true body (`python -m
 * flag_avatar.device standing-rise`). It differs by mocap source (the Bandai bodies stand 3.3 cm above
 * the rest eyes, HDM05's 2 cm below), so the sets trained without the Bandai data have their own. The
 * calibration that matches a set's training bodies gives it the body it was trained to expect: `default`
 * for the 'default' and 'temporal' sets, `commercial` for 'commercial' and 'commercial-temporal'.
 */
export const STANDING_EYE_RISES = { default: 0.0313, commercial: -0.0215 } as const;

/** The default set's STANDING_EYE_RISES, the calibration's default. */
export const STANDING_EYE_RISE = STANDING_EYE_RISES.default;

/** |betas| the calibration may use; the solver flags |beta| > 3 as out of distribution. */
export const MAX_HEIGHT_BETA = 3;

const states = new WeakMap<BodyModel, BodyState>();

/** The body's linear height mapping (height = h0 + coef . betas); throws where the body file has none. @internal */
export function mapping(body: BodyModel): { h0: number; coef: readonly number[] } {
  const m = body.heightMapping;
  if (!m || !(Math.abs(m.coef[0]) > 1e-6)) throw new BodyInputError('body', 'the body file has no height mapping (shape_space.height in its header)');
  return m;
}

function checkShape(shape: ArrayLike<number> | undefined): void {
  if (shape === undefined) return;
  if (typeof shape !== 'object' || shape === null || typeof shape.length !== 'number' || shape.length > NUM_BETAS - 1) {
    throw new FlagInputError('shape', `expected up to ${NUM_BETAS - 1} betas (betas[1..]), got ${describe(shape)}`);
  }
  for (let i = 0; i < shape.length; i++) if (!Number.isFinite(shape[i])) throw new FlagInputError(`shape[${i}]`, `expected a finite number, got ${describe(shape[i])}`);
}

/** Throws FlagInputError naming `betas` (or the entry) unless it holds NUM_BETAS finite numbers. @internal */
export function checkBetas(betas: ArrayLike<number>): void {
  if (typeof betas !== 'object' || betas === null || betas.length !== NUM_BETAS) throw new FlagInputError('betas', `expected ${NUM_BETAS} numbers, got ${describe(betas)}`);
  for (let i = 0; i < NUM_BETAS; i++) if (!Number.isFinite(betas[i])) throw new FlagInputError(`betas[${i}]`, `expected a finite number, got ${describe(betas[i])}`);
}

/** The standing height (m) of a body of `betas` through the body's linear height mapping (calibration.py heights_of). */
export function bodyHeight(body: BodyModel, betas: ArrayLike<number>): number {
  const m = mapping(body);
  checkBetas(betas);
  let h = m.h0;
  for (let i = 0; i < NUM_BETAS; i++) h += m.coef[i] * betas[i];
  return h;
}

/** The heights the calibration reaches with |betas[0]| <= MAX_HEIGHT_BETA (the others at zero), m. */
export function heightRange(body: BodyModel): [number, number] {
  const m = mapping(body);
  return [m.h0 - MAX_HEIGHT_BETA * Math.abs(m.coef[0]), m.h0 + MAX_HEIGHT_BETA * Math.abs(m.coef[0])];
}

/** Betas of a standing height (m): betas[1..] = `shape` (default zeros), betas[0] solved, within +-MAX_HEIGHT_BETA. */
export function betasForHeight(body: BodyModel, height: number, shape?: ArrayLike<number>): Float32Array {
  if (typeof height !== 'number' || !Number.isFinite(height)) throw new FlagInputError('height', `expected a finite number of metres, got ${describe(height)}`);
  checkShape(shape);
  const m = mapping(body);
  const betas = new Float32Array(NUM_BETAS);
  let rest = m.h0;
  for (let i = 0; shape && i < shape.length; i++) {
    betas[i + 1] = shape[i];
    rest += m.coef[i + 1] * betas[i + 1];
  }
  betas[0] = Math.max(-MAX_HEIGHT_BETA, Math.min(MAX_HEIGHT_BETA, (height - rest) / m.coef[0]));
  return betas;
}

/** The standing height (m) whose rest point `rise(height)` above the head joint is at `y`; bisection. */
function solveHeight(body: BodyModel, y: number, shape: ArrayLike<number> | undefined, rise: (h: number) => number): number {
  let state = states.get(body);
  if (!state) states.set(body, (state = body.createState()));
  const s = state;
  const at = (h: number): number => body.restJoints(betasForHeight(body, h, shape), s)[HEAD * 3 + 1] + rise(h);
  let [lo, hi] = heightRange(body);
  if (y <= at(lo)) return lo;
  if (y >= at(hi)) return hi;
  for (let i = 0; i < 40; i++) {
    const mid = (lo + hi) / 2;
    if (at(mid) < y) lo = mid;
    else hi = mid;
  }
  return (lo + hi) / 2;
}

/** The standing height (m) whose rest head joint is `headY` above the floor (clamped to heightRange). */
export function heightForHead(body: BodyModel, headY: number, shape?: ArrayLike<number>): number {
  if (typeof headY !== 'number' || !Number.isFinite(headY)) throw new FlagInputError('headY', `expected a finite number of metres, got ${describe(headY)}`);
  return solveHeight(body, headY, shape, () => 0);
}

function checkRise(rise: number, field: string): void {
  if (typeof rise !== 'number' || !(Math.abs(rise) <= 0.2)) throw new FlagInputError(field, `expected metres within +-0.2 (see STANDING_EYE_RISES), got ${describe(rise)}`);
}

/**
 * The standing height (m) whose eyes standing straight (the rest head joint plus the default viewer
 * offset, raised by `standingEyeRise`, both scaled with the height) are `viewerY` above the floor: what a
 * headset's viewer height says while its wearer stands straight. Clamped to heightRange.
 */
export function heightForViewer(body: BodyModel, viewerY: number, shape?: ArrayLike<number>, standingEyeRise: number = STANDING_EYE_RISE): number {
  if (typeof viewerY !== 'number' || !Number.isFinite(viewerY)) throw new FlagInputError('viewerY', `expected a finite number of metres, got ${describe(viewerY)}`);
  checkRise(standingEyeRise, 'standingEyeRise');
  return solveHeight(body, viewerY, shape, (h) => ((standingEyeRise - VIEWER_TO_HEAD[1]) * h) / VIEWER_REFERENCE_HEIGHT);
}

export interface HeightCalibrationOptions {
  /** Seconds of viewer heights to collect. Default 2. */
  readonly seconds?: number;
  /** Betas[1..] kept as given. Default zeros. */
  readonly shape?: ArrayLike<number>;
  /** How far above the body's rest eyes the model set's training bodies stand: STANDING_EYE_RISES[set]. Default STANDING_EYE_RISE (the default set's). */
  readonly standingEyeRise?: number;
}

export interface HeightEstimate {
  /** Standing height, m. */
  readonly height: number;
  /** The body shape of that height, for create({ betas }) or solve(..., { betas }). */
  readonly betas: Float32Array;
  /** The median viewer height the estimate came from, m above the floor. */
  readonly viewerHeight: number;
  /** The height was outside heightRange() and was clamped to it. */
  readonly clamped: boolean;
}

/**
 * Collects the viewer's height for `seconds` while the wearer stands straight (ask them to), then
 * gives the standing height and betas: `add()` each frame's viewer height until it returns an estimate.
 * The median ignores a glance down or a bob.
 */
export class HeightCalibration {
  private readonly shape: ArrayLike<number> | undefined;
  private readonly standingEyeRise: number;
  private readonly heights: TimedMedian;
  private result: HeightEstimate | null = null;

  constructor(
    private readonly body: BodyModel,
    options: HeightCalibrationOptions = {},
  ) {
    mapping(body);
    this.heights = new TimedMedian(calibrationSeconds(options.seconds));
    checkShape(options.shape);
    const rise = options.standingEyeRise ?? STANDING_EYE_RISE;
    checkRise(rise, 'options.standingEyeRise');
    this.standingEyeRise = rise;
    this.shape = options.shape === undefined ? undefined : Array.from(options.shape);
  }

  /** One frame: the viewer's height above the floor (m) at `time` (ms). Returns the estimate once `seconds` have passed. */
  add(viewerY: number, time: number): HeightEstimate | null {
    if (typeof viewerY !== 'number' || !Number.isFinite(viewerY)) throw new FlagInputError('viewerY', `expected a finite number of metres, got ${describe(viewerY)}`);
    if (typeof time !== 'number' || !Number.isFinite(time)) throw new FlagInputError('time', `expected a finite number of milliseconds, got ${describe(time)}`);
    if (this.result) return this.result;
    if (this.heights.add(viewerY, time)) this.result = this.estimate();
    return this.result;
  }

  /** The estimate from what was collected so far (null before the first frame). */
  estimate(): HeightEstimate | null {
    const viewerHeight = this.heights.median();
    if (viewerHeight === null) return null;
    const height = heightForViewer(this.body, viewerHeight, this.shape, this.standingEyeRise);
    const [lo, hi] = heightRange(this.body);
    return { height, betas: betasForHeight(this.body, height, this.shape), viewerHeight, clamped: height <= lo || height >= hi };
  }

  /** True once `seconds` of heights were collected. */
  get ready(): boolean {
    return this.result !== null;
  }

  /** Starts over (the wearer stands straight again). */
  reset(): void {
    this.heights.reset();
    this.result = null;
  }
}
