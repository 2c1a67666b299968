// The options of what solve() does around the models (fit, smoothing, time, sample drift), as create()
// and solve() take them, checked once on the calling thread; FlagInputError names the bad field.
import { describe, FlagInputError } from '../errors/index.js';
import { LATENT_FIT_DEFAULTS, LATENT_FIT_PRIORS, type LatentFitOptions, MAX_FIT_ITERATIONS, MAX_JACOBIAN_REUSE } from '../fit/index.js';
import type { SmoothingOptions } from '../smoothing/index.js';
import { type ContactSource, FEET_DEFAULTS, type FeetOptions, type FootContacts } from '../feet/index.js';

/**
 * How the hands are brought onto their trackers after the model.
 * - `'none'`: the model's pose as decoded.
 * - `'latent'`: z is fitted so the decoded wrists reach the trackers (the pose stays one the flow generates).
 * - `'ik'`: two-bone arm IK onto the trackers on top of the decoded pose.
 * - `'latent+ik'`: the latent fit, then IK for what it leaves.
 */
export type FitMode = 'none' | 'latent' | 'ik' | 'latent+ik';
export const FIT_MODES: readonly FitMode[] = ['none', 'latent', 'ik', 'latent+ik'];

/**
 * What happens to the feet after the model.
 * - `'none'`: the model's legs as decoded.
 * - `'plant'`: a foot in contact is held where it touched down, on the floor, by leg IK; every sole
 *   point stays above the floor (solve() streams only; see `CreateOptions.feet`).
 */
export type FeetMode = 'none' | 'plant';
export const FEET_MODES: readonly FeetMode[] = ['none', 'plant'];

export interface PostSolveOptions {
  /** Default `'none'`. */
  feet?: FeetMode;
  /**
   * With `feet: 'plant'`: this frame's contact probabilities (0..1 per foot), from a contact estimate
   * of your own. Omitted: the avatar's contact source (`CreateOptions.feet.contactSource`) estimates them.
   */
  contacts?: FootContacts;
  /** Default `'none'`. */
  fit?: FitMode;
  /** Smooth the main result over time with the avatar's One Euro filter (solve() only). Default false. */
  smooth?: boolean;
  /**
   * The frame's time in ms on a steady clock: `XRFrame.predictedDisplayTime` or `performance.now()`
   * (the default). Drives smoothing, the drift of unseeded samples and a temporal model's window, whose
   * slots are resampled from these times (pass the tracking's own time, not the time of the call).
   */
  time?: number;
  /** Settings of the latent fit (`fit: 'latent'` or `'latent+ik'`); see LATENT_FIT_DEFAULTS. */
  latentFit?: LatentFitOptions;
}

export interface PostCreateOptions {
  /** One Euro parameters and restart thresholds of `smooth: true`. */
  smoothing?: SmoothingOptions;
  /**
   * Seconds over which unseeded `latent: 'sample'` draws of solve() decorrelate: each frame's draw is
   * exact, consecutive ones are close, so the sampled body drifts. Default 2.
   */
  sampleTimeConstant?: number;
  /** Floor, release blend, crouch and contact thresholds of `feet: 'plant'`, and where contacts come from. */
  feet?: FeetCreateOptions;
}

export interface FeetCreateOptions extends FeetOptions {
  /**
   * Where the per-foot contact probabilities come from, one per avatar stream. Default: the model set's
   * contact net (`LearnedContacts` over the contacts.onnx its manifest's `contacts` entry names), or,
   * for a set without one, the kinematic estimate (`KinematicContacts`).
   */
  contactSource?: ContactSource;
}

export interface ParsedPost {
  readonly fit: FitMode;
  readonly smooth: boolean;
  readonly time: number;
  /** Set when the latent fit runs. */
  readonly latentFit: Required<LatentFitOptions> | null;
  readonly feet: FeetMode;
  /** The caller's contacts for this frame, or null: the contact source's. */
  readonly contacts: FootContacts | null;
}

export function readPostOptions(options: PostSolveOptions, batch: boolean): ParsedPost {
  const fit = options.fit ?? 'none';
  if (!FIT_MODES.includes(fit)) throw new FlagInputError('options.fit', `expected one of ${FIT_MODES.map((m) => `'${m}'`).join(', ')}, got ${describe(fit)}`);
  const smooth = options.smooth ?? false;
  if (typeof smooth !== 'boolean') throw new FlagInputError('options.smooth', `expected a boolean, got ${describe(smooth)}`);
  if (smooth && batch) throw new FlagInputError('options.smooth', 'solveBatch() frames are independent; smooth a stream of solve() calls');
  const time = options.time ?? performance.now();
  if (typeof time !== 'number' || !Number.isFinite(time)) throw new FlagInputError('options.time', `expected a finite number of ms, got ${describe(time)}`);
  const latentFit = fit === 'latent' || fit === 'latent+ik' ? readLatentFit(options.latentFit) : null;
  const feet = options.feet ?? 'none';
  if (!FEET_MODES.includes(feet)) throw new FlagInputError('options.feet', `expected one of ${FEET_MODES.map((m) => `'${m}'`).join(', ')}, got ${describe(feet)}`);
  if (feet === 'plant' && batch) throw new FlagInputError('options.feet', 'solveBatch() frames are independent; plant the feet of a stream of solve() calls');
  const contacts = readContacts(options.contacts, feet);
  return { fit, smooth, time, latentFit, feet, contacts };
}

function readContacts(c: FootContacts | undefined, feet: FeetMode): FootContacts | null {
  if (c === undefined) return null;
  if (feet !== 'plant') throw new FlagInputError('options.contacts', "contacts are read by feet: 'plant' only");
  if (typeof c !== 'object' || c === null) throw new FlagInputError('options.contacts', `expected { left, right } probabilities, got ${describe(c)}`);
  for (const k of ['left', 'right'] as const) {
    const v = c[k];
    if (typeof v !== 'number' || !(v >= 0 && v <= 1)) throw new FlagInputError(`options.contacts.${k}`, `expected a probability in [0, 1], got ${describe(v)}`);
  }
  return { left: c.left, right: c.right };
}

function readLatentFit(o: LatentFitOptions | undefined): Required<LatentFitOptions> {
  if (o === undefined) return LATENT_FIT_DEFAULTS;
  if (typeof o !== 'object' || o === null) throw new FlagInputError('options.latentFit', `expected an object, got ${describe(o)}`);
  const r = { ...LATENT_FIT_DEFAULTS, ...o };
  if (!Number.isInteger(r.iterations) || r.iterations < 0 || r.iterations > MAX_FIT_ITERATIONS) {
    throw new FlagInputError('options.latentFit.iterations', `expected an integer in [0, ${MAX_FIT_ITERATIONS}], got ${describe(r.iterations)}`);
  }
  for (const k of ['sigmaPosition', 'sigmaRotation', 'step'] as const) {
    if (typeof r[k] !== 'number' || !(r[k] > 0) || !Number.isFinite(r[k])) throw new FlagInputError(`options.latentFit.${k}`, `expected a positive number, got ${describe(r[k])}`);
  }
  if (typeof r.damping !== 'number' || !(r.damping >= 0) || !Number.isFinite(r.damping)) {
    throw new FlagInputError('options.latentFit.damping', `expected a number >= 0, got ${describe(r.damping)}`);
  }
  if (!Number.isInteger(r.jacobianReuse) || r.jacobianReuse < 0 || r.jacobianReuse > MAX_JACOBIAN_REUSE) {
    throw new FlagInputError('options.latentFit.jacobianReuse', `expected an integer in [0, ${MAX_JACOBIAN_REUSE}], got ${describe(r.jacobianReuse)}`);
  }
  if (!LATENT_FIT_PRIORS.includes(r.prior)) {
    throw new FlagInputError('options.latentFit.prior', `expected one of ${LATENT_FIT_PRIORS.map((p) => `'${p}'`).join(', ')}, got ${describe(r.prior)}`);
  }
  return r;
}

/** Validates create()'s options of the stream state and the smoothing; throws FlagInputError naming the field. */
export function readPostCreateOptions(options: PostCreateOptions): PostCreateOptions {
  const tc = options.sampleTimeConstant;
  if (tc !== undefined && (typeof tc !== 'number' || !(tc > 0) || !Number.isFinite(tc))) {
    throw new FlagInputError('options.sampleTimeConstant', `expected a positive number of seconds, got ${describe(tc)}`);
  }
  return { smoothing: readSmoothing(options.smoothing), sampleTimeConstant: tc, feet: readFeet(options.feet) };
}

function readFeet(o: FeetCreateOptions | undefined): FeetCreateOptions {
  if (o === undefined) return {};
  if (typeof o !== 'object' || o === null) throw new FlagInputError('options.feet', `expected an object, got ${describe(o)}`);
  const v = { ...FEET_DEFAULTS, ...o };
  if (typeof v.floorHeight !== 'number' || !Number.isFinite(v.floorHeight)) throw new FlagInputError('options.feet.floorHeight', `expected a finite number of metres, got ${describe(v.floorHeight)}`);
  for (const k of ['releaseTime', 'maxPelvisDrop', 'dropTime', 'touchdownLead'] as const) {
    if (typeof v[k] !== 'number' || !(v[k] >= 0) || !Number.isFinite(v[k])) throw new FlagInputError(`options.feet.${k}`, `expected a number >= 0, got ${describe(v[k])}`);
  }
  for (const k of ['maxGap', 'teleportDistance', 'maxSlip'] as const) {
    if (typeof v[k] !== 'number' || !(v[k] > 0) || !Number.isFinite(v[k])) throw new FlagInputError(`options.feet.${k}`, `expected a positive number, got ${describe(v[k])}`);
  }
  if (typeof v.stretchLimit !== 'number' || !(v.stretchLimit > 0 && v.stretchLimit <= 1)) throw new FlagInputError('options.feet.stretchLimit', `expected a number in (0, 1], got ${describe(v.stretchLimit)}`);
  for (const k of ['softReach', 'contactOn', 'contactOff'] as const) {
    if (typeof v[k] !== 'number' || !(v[k] >= 0 && v[k] <= 1)) throw new FlagInputError(`options.feet.${k}`, `expected a number in [0, 1], got ${describe(v[k])}`);
  }
  if (v.contactOff > v.contactOn) throw new FlagInputError('options.feet.contactOff', `expected at most contactOn (${v.contactOn}), got ${describe(v.contactOff)}`);
  const src = o.contactSource;
  if (src !== undefined && (typeof src !== 'object' || src === null || typeof src.estimate !== 'function' || typeof src.reset !== 'function')) {
    throw new FlagInputError('options.feet.contactSource', `expected an object with estimate() and reset(), got ${describe(src)}`);
  }
  return o;
}

function readSmoothing(o: SmoothingOptions | undefined): SmoothingOptions {
  if (o === undefined) return {};
  if (typeof o !== 'object' || o === null) throw new FlagInputError('options.smoothing', `expected an object, got ${describe(o)}`);
  for (const k of ['minCutoff', 'dCutoff', 'teleportDistance', 'maxGap'] as const) {
    const v = o[k];
    if (v !== undefined && (typeof v !== 'number' || !(v > 0) || !Number.isFinite(v))) {
      throw new FlagInputError(`options.smoothing.${k}`, `expected a positive number, got ${describe(v)}`);
    }
  }
  if (o.beta !== undefined && (typeof o.beta !== 'number' || !(o.beta >= 0) || !Number.isFinite(o.beta))) {
    throw new FlagInputError('options.smoothing.beta', `expected a number >= 0, got ${describe(o.beta)}`);
  }
  return o;
}
