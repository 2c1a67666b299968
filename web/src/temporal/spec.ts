// What a temporal model set's manifest.json says about its window ("temporal": { window, rate,
// features }): the model reads the last `window` frames of tracking resampled at `rate` Hz and turns
// them into `features` numbers that join every model's condition.

/** A temporal model's window, as its manifest describes it. */
export interface TemporalSpec {
  /** T: slots in the window; slot T-1 is the current frame. */
  readonly window: number;
  /** Slots per second: slot k is the time now - (T-1-k) / rate. */
  readonly rate: number;
  /** F: length of the `temporal` vector temporal.onnx makes and the other models read. */
  readonly features: number;
}

/** The extra model of a temporal set, beside the manifest. */
export const TEMPORAL_FILE = 'temporal.onnx';

// Far beyond any sensible model; they keep a corrupt manifest from allocating absurd windows.
export const MAX_WINDOW = 1024;
export const MAX_RATE = 1000;
export const MAX_FEATURES = 4096;

/**
 * Reads the manifest's `temporal` entry (absent or null: a per-frame model). `bad` throws the
 * manifest's own error type naming the problem.
 */
export function parseTemporalSpec(value: unknown, bad: (what: string) => never): TemporalSpec | null {
  if (value === undefined || value === null) return null;
  if (typeof value !== 'object' || Array.isArray(value)) bad('temporal must be an object { window, rate, features }');
  const t = value as Record<string, unknown>;
  const { window, rate, features } = t;
  if (typeof window !== 'number' || !Number.isInteger(window) || window < 2 || window > MAX_WINDOW) {
    bad(`temporal.window must be an integer in [2, ${MAX_WINDOW}] (a window of 1 is a per-frame model: leave temporal out)`);
  }
  if (typeof rate !== 'number' || !Number.isFinite(rate) || !(rate > 0) || rate > MAX_RATE) bad(`temporal.rate must be a number of Hz in (0, ${MAX_RATE}]`);
  if (typeof features !== 'number' || !Number.isInteger(features) || features < 1 || features > MAX_FEATURES) {
    bad(`temporal.features must be an integer in [1, ${MAX_FEATURES}]`);
  }
  return { window: window as number, rate: rate as number, features: features as number };
}
