// The real Web Worker path in Chromium: the library from source through the dev server, models from
// public/models, inference in a module worker, latest-wins across the worker boundary. A temporal set
// keeps its tracking history on the page; each solve's window crosses to the worker as transferred arrays.
import { resolve } from 'node:path';
import type { Page } from 'playwright-core';
import { describe, expect, it } from 'vitest';
import { useDevServerPage } from './support/server.js';

// The dev server serves files of the workspace under /@fs/<absolute path>.
const entry = `/@fs${resolve(import.meta.dirname, '../../web/src/index.ts')}`;

interface Outcome {
  usesWorker: boolean;
  head: number[];
  finite: boolean;
  statuses: string[];
  maxDiffToInPage: number;
  inputError: { name: string; field: string; isClass: boolean };
  disposedError: string;
}

interface TemporalOutcome {
  usesWorker: boolean;
  temporal: { window: number; rate: number; features: number } | null;
  statuses: string[];
  finite: boolean;
  validSlots: number[];
  restarts: (string | null)[];
  headError: number;
  afterReset: { validSlots: number; restart: string | null; finite: boolean };
  next: { validSlots: number; restart: string | null };
  maxDiffToInPage: number;
}

describe('FlagAvatar with worker: true in Chromium', () => {
  let page: Page;
  let errors: string[];
  useDevServerPage((s) => ({ page, errors } = s));

  // backend 'onnxruntime' on both sides: 'auto' would set the TypeScript engine's first solves against
  // onnxruntime's, which agree to float32 rounding, not to the bit these comparisons ask.
  it('solves in a module worker, supersedes bursts, keeps error classes', async () => {
    // Passed as source text so the test runner's transforms never touch the browser-side import().
    const outcome = (await page.evaluate(`(async (src) => {
      const lib = await import(src);
      const input = {
        head: { position: [0.2, 1.6, -0.3], quaternion: [0, 0.2588, 0, 0.9659] },
        leftHand: { position: [-0.1, 1.1, -0.6], quaternion: [0, 0, 0, 1] },
        rightHand: { tracked: false },
      };
      const avatar = await lib.FlagAvatar.create({ modelBaseUrl: '/models/', worker: true, numThreads: 1, backend: 'onnxruntime' });
      const first = await avatar.solve(input, { latent: 'sample', samples: 4, seed: 3 });
      if (first.status !== 'ok') throw new Error('first solve superseded');
      const burst = await Promise.all([0, 1, 2, 3].map((i) => avatar.solve({ ...input, head: { ...input.head, position: [0.2, 1.6 - i * 0.01, -0.3] } })));
      // Same request on the page's own thread: the worker must give the same numbers.
      const local = await lib.FlagAvatar.create({ modelBaseUrl: '/models/', worker: false, numThreads: 1, backend: 'onnxruntime' });
      const here = await local.solve(input, { latent: 'sample', samples: 4, seed: 3 });
      if (here.status !== 'ok') throw new Error('local solve superseded');
      let maxDiff = 0;
      for (let k = 0; k < 66; k++) maxDiff = Math.max(maxDiff, Math.abs(here.joints[k] - first.joints[k]));
      await local.dispose();
      let inputError = { name: '', field: '', isClass: false };
      try {
        await avatar.solve({ ...input, head: { position: [0, Number.NaN, 0], quaternion: [0, 0, 0, 1] } });
      } catch (e) {
        inputError = { name: e.name, field: e.field, isClass: e instanceof lib.FlagInputError };
      }
      await avatar.dispose();
      const disposedError = await avatar.solve(input).then(() => 'none', (e) => e.name);
      const all = [first.pose, first.joints, first.quaternions, first.uncertainty ?? new Float32Array(0)];
      return {
        usesWorker: avatar.usesWorker,
        head: Array.from(first.joints.subarray(45, 48)),
        finite: all.every((a) => Array.from(a).every(Number.isFinite)),
        statuses: burst.map((r) => r.status),
        maxDiffToInPage: maxDiff,
        inputError,
        disposedError,
      };
    })(${JSON.stringify(entry)})`)) as Outcome;
    expect(outcome.usesWorker).toBe(true);
    expect(outcome.finite).toBe(true);
    outcome.head.forEach((v, k) => expect(v).toBeCloseTo([0.2, 1.6, -0.3][k], 4));
    expect(outcome.statuses).toEqual(['ok', 'superseded', 'superseded', 'ok']);
    expect(outcome.maxDiffToInPage).toBeLessThan(1e-5);
    expect(outcome.inputError).toEqual({ name: 'FlagInputError', field: 'head.position', isClass: true });
    expect(outcome.disposedError).toBe('FlagDisposedError');
    expect(errors).toEqual([]);
  });

  it('a worker killed mid-stream: the waiting solve and the next ones reject with FlagWorkerError, nothing hangs', async () => {
    const outcome = (await page.evaluate(`(async (src) => {
      const lib = await import(src);
      // Keep a handle on the workers the page starts, to kill the library's the way a browser would.
      const started = [];
      const Native = globalThis.Worker;
      globalThis.Worker = class extends Native {
        constructor(...args) {
          super(...args);
          started.push(this);
        }
      };
      const input = {
        head: { position: [0, 1.6, 0], quaternion: [0, 0, 0, 1] },
        leftHand: { position: [-0.25, 1.1, -0.3], quaternion: [0, 0, 0, 1] },
        rightHand: { position: [0.25, 1.1, -0.3], quaternion: [0, 0, 0, 1] },
      };
      const avatar = await lib.FlagAvatar.create({ modelBaseUrl: '/models/', worker: true, numThreads: 1, workerTimeoutMs: 1500, warmup: 0 });
      globalThis.Worker = Native;
      let solved = 0;
      for (let i = 0; i < 10; i++) if ((await avatar.solve(input)).status === 'ok') solved++;
      const mine = started.find((w) => w instanceof Native);
      const t0 = performance.now();
      const pending = avatar.solve(input, { latent: 'sample', samples: 32 });
      mine.terminate();
      const first = await pending.then(() => null, (e) => ({ name: e.name, reason: e.reason, isClass: e instanceof lib.FlagWorkerError, ms: performance.now() - t0 }));
      const next = await avatar.solve(input).then(() => null, (e) => ({ name: e.name, reason: e.reason }));
      await avatar.dispose();
      return { solved, workers: started.length, first, next };
    })(${JSON.stringify(entry)})`)) as { solved: number; workers: number; first: { name: string; reason: string; isClass: boolean; ms: number } | null; next: { name: string; reason: string } | null };
    expect(outcome.solved).toBe(10);
    expect(outcome.workers).toBeGreaterThanOrEqual(1);
    // Killed before it answered (a 32-sample solve takes far longer than posting terminate()).
    expect(outcome.first).toMatchObject({ name: 'FlagWorkerError', reason: 'unresponsive', isClass: true });
    expect(outcome.first?.ms).toBeGreaterThanOrEqual(1400);
    expect(outcome.first?.ms).toBeLessThan(10_000);
    expect(outcome.next).toEqual({ name: 'FlagWorkerError', reason: 'unresponsive' });
    expect(errors).toEqual([]);
  });

  it('a temporal model set: streams 60 timestamped frames, fills the window, and reset() makes the next frame a cold start', async () => {
    // Passed as source text so the test runner's transforms never touch the browser-side import().
    const outcome = (await page.evaluate(`(async (src) => {
      const lib = await import(src);
      const frame = (i) => {
        const t = i / 30, yaw = 0.5 * t;
        const q = [0, Math.sin(yaw / 2), 0, Math.cos(yaw / 2)];
        const head = [0.2 * t, 1.6 + 0.02 * Math.sin(5 * t), -0.4 * t];
        return {
          head: { position: head, quaternion: q },
          leftHand: { position: [head[0] - 0.25, 1.1 + 0.05 * Math.sin(4 * t), head[2] - 0.3], quaternion: q },
          rightHand: i >= 40 && i < 48 ? null : { position: [head[0] + 0.25, 1.1, head[2] - 0.3], quaternion: q },
        };
      };
      const options = (i) => ({ time: 1000 + i * 1000 / 30, fit: 'latent+ik', smooth: true });
      const avatar = await lib.FlagAvatar.create({ modelBaseUrl: '/models/temporal/', worker: true, numThreads: 1, warmup: 2, backend: 'onnxruntime' });
      const results = [];
      for (let i = 0; i < 60; i++) results.push(await avatar.solve(frame(i), options(i)));
      const ok = results.filter((r) => r.status === 'ok');
      const finite = (r) => [r.pose, r.joints, r.quaternions, r.worldPose, r.translation].every((a) => Array.from(a).every(Number.isFinite));
      const last = ok[ok.length - 1];
      const want = frame(59).head.position;
      const headError = Math.hypot(...[0, 1, 2].map((k) => last.joints[45 + k] - want[k]));
      avatar.reset();
      const afterReset = await avatar.solve(frame(60), options(60));
      const next = await avatar.solve(frame(61), options(61));
      // The same stream on the page's own thread: the windows must have crossed unchanged.
      const local = await lib.FlagAvatar.create({ modelBaseUrl: '/models/temporal/', worker: false, numThreads: 1, warmup: 0, backend: 'onnxruntime' });
      let here;
      for (let i = 0; i < 60; i++) here = await local.solve(frame(i), options(i));
      let maxDiff = 0;
      for (let k = 0; k < 66; k++) maxDiff = Math.max(maxDiff, Math.abs(here.joints[k] - last.joints[k]));
      await local.dispose();
      await avatar.dispose();
      return {
        usesWorker: avatar.usesWorker,
        temporal: avatar.temporal,
        statuses: results.map((r) => r.status),
        finite: ok.every(finite),
        validSlots: ok.map((r) => r.temporal.validSlots),
        restarts: ok.map((r) => r.temporal.restart),
        headError,
        afterReset: { validSlots: afterReset.temporal.validSlots, restart: afterReset.temporal.restart, finite: finite(afterReset) },
        next: { validSlots: next.temporal.validSlots, restart: next.temporal.restart },
        maxDiffToInPage: maxDiff,
      };
    })(${JSON.stringify(entry)})`)) as TemporalOutcome;
    expect(outcome.usesWorker).toBe(true);
    expect(outcome.temporal).toEqual({ window: 30, rate: 30, features: 32 });
    expect(outcome.statuses).toEqual(new Array(60).fill('ok'));
    expect(outcome.finite).toBe(true);
    expect(outcome.validSlots).toEqual(Array.from({ length: 60 }, (_, i) => Math.min(30, i + 1)));
    expect(outcome.restarts).toEqual(['first', ...new Array(59).fill(null)]);
    expect(outcome.headError).toBeLessThan(1e-4);
    expect(outcome.afterReset).toEqual({ validSlots: 1, restart: 'reset', finite: true });
    expect(outcome.next).toEqual({ validSlots: 2, restart: null });
    expect(outcome.maxDiffToInPage).toBeLessThan(1e-5);
    expect(errors).toEqual([]);
  });
});
