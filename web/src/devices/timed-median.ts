// What both body calibrations collect: one number a frame for some seconds from the first, then their
// median, which ignores a glance down, a bob or a dropped arm.
import { describe, FlagInputError } from '../errors/index.js';

/** Validates a calibration's `options.seconds` (default 2). @internal */
export function calibrationSeconds(seconds: unknown = 2): number {
  if (typeof seconds !== 'number' || !(seconds >= 0) || !Number.isFinite(seconds)) throw new FlagInputError('options.seconds', `expected a number of seconds >= 0, got ${describe(seconds)}`);
  return seconds;
}

/** @internal */
export class TimedMedian {
  private readonly values: number[] = [];
  private start: number | null = null;

  constructor(private readonly seconds: number) {}

  /** Adds `value` at `time` (ms); true once `seconds` have passed since the first. */
  add(value: number, time: number): boolean {
    this.start ??= time;
    this.values.push(value);
    return time - this.start >= this.seconds * 1000;
  }

  get count(): number {
    return this.values.length;
  }

  /** The median so far (null before the first value). */
  median(): number | null {
    const n = this.values.length;
    if (n === 0) return null;
    const sorted = [...this.values].sort((a, b) => a - b);
    return n % 2 ? sorted[(n - 1) / 2] : (sorted[n / 2 - 1] + sorted[n / 2]) / 2;
  }

  reset(): void {
    this.values.length = 0;
    this.start = null;
  }
}
