// A temporal model set in Chromium through the Web Worker: the page keeps the tracking history, each
// solve's window crosses to the worker as transferred arrays, reset() starts the history afresh.
import { resolve } from 'node:path';
import type { Browser, Page } from 'playwright-core';
import type { ViteDevServer } from 'vite';
import { afterAll, beforeAll, describe, expect, it } from 'vitest';
import { launchChromium } from './support/browser.js';
import { startDemoServer } from './support/server.js';

// The dev server serves files of the workspace under /@fs/<absolute path>, and public/ at /.
const entry = `/@fs${resolve(import.meta.dirname, '../../web/src/index.ts')}`;

interface Outcome {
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

describe('a temporal model in Chromium with worker: true', () => {
  let browser: Browser;
  let server: ViteDevServer;
  let page: Page;
  const errors: string[] = [];

  beforeAll(async () => {
    let url: string;
    ({ server, url } = await startDemoServer());
    browser = await launchChromium();
    page = await browser.newPage();
    page.on('pageerror', (err) => errors.push(err.message));
    await page.goto(url, { waitUntil: 'load' });
  });

  afterAll(async () => {
    await browser?.close();
    await server?.close();
  });

  it('streams 60 timestamped frames, fills the window, and reset() makes the next frame a cold start', async () => {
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
      const avatar = await lib.FlagAvatar.create({ modelBaseUrl: '/models/temporal/', worker: true, numThreads: 1, warmup: 2 });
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
      const local = await lib.FlagAvatar.create({ modelBaseUrl: '/models/temporal/', worker: false, numThreads: 1, warmup: 0 });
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
    })(${JSON.stringify(entry)})`)) as Outcome;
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
