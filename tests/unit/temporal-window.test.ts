// The library's tracking history reproduces the golden vectors of its Python reference
// (tests/fixtures/temporal-window.json, written by python -m flag_avatar.model.stream): the same restarts,
// the same samples kept, the same windows to 1e-6.
import { describe, expect, it } from 'vitest';
import { allocateWindow, TrackingHistory } from '../../web/src/temporal/index.js';
import { loadFixture } from './fixtures.js';

interface WindowFixture {
  window: number;
  rate: number;
  max_gap_s: number;
  teleport_m: number;
  streams: {
    name: string;
    times_ms: number[];
    frames: number[][];
    restart: (string | null)[];
    buffered: number[];
    checks: { step: number; window: number[]; window_visible: number[]; window_valid: number[] }[];
  }[];
}

const fx = loadFixture<WindowFixture>('temporal-window.json');

function maxDiff(a: ArrayLike<number>, b: readonly number[]): number {
  expect(a.length).toBe(b.length);
  let m = 0;
  for (let i = 0; i < b.length; i++) m = Math.max(m, Math.abs(a[i] - b[i]));
  return m;
}

describe('TrackingHistory against tests/fixtures/temporal-window.json', () => {
  it('covers the streams the brief names', () => {
    expect(fx.streams.map((s) => s.name)).toEqual(['rate_90hz', 'rate_15hz', 'dropped_30hz', 'hand_lost_72hz', 'cold_start_3', 'reset_by_gap', 'teleport_time_repeat']);
    expect(fx.window).toBe(30);
    expect(fx.rate).toBe(30);
  });

  it.each(fx.streams.map((s) => [s.name, s] as const))('%s', (_name, s) => {
    const h = new TrackingHistory({ window: fx.window, rate: fx.rate }, { maxGap: fx.max_gap_s, teleportDistance: fx.teleport_m });
    const checks = new Map(s.checks.map((c) => [c.step, c]));
    let compared = 0;
    s.frames.forEach((frame, step) => {
      expect(h.push(Float64Array.from(frame), 0, s.times_ms[step]), `restart at step ${step}`).toBe(s.restart[step]);
      expect(h.size, `samples kept at step ${step}`).toBe(s.buffered[step]);
      const c = checks.get(step);
      if (!c) return;
      const w = allocateWindow(1, fx.window);
      h.writeWindow(w, 0);
      expect(maxDiff(w.window, c.window), `window at step ${step}`).toBeLessThan(1e-6);
      expect(Array.from(w.visible)).toEqual(c.window_visible);
      expect(Array.from(w.valid)).toEqual(c.window_valid);
      compared++;
    });
    expect(compared).toBe(s.checks.length);
  });
});
