// Two pages of one browser share a room over a BroadcastChannel, no server: one page drives two remote
// users with scripted poses (one clean, one through a lossy link that drops, delays and duplicates
// packets), the other solves both with an AvatarRoom every frame. The clean user's body follows its
// script within a stated latency; the lossy one's body stays finite throughout.
import { resolve } from 'node:path';
import type { Browser, BrowserContext, Page } from 'playwright-core';
import type { ViteDevServer } from 'vite';
import { afterAll, beforeAll, describe, expect, it } from 'vitest';
import { launchChromium } from './support/browser.js';
import { startDemoServer } from './support/server.js';

// The dev server serves files of the workspace under /@fs/<absolute path>.
const coreEntry = `/@fs${resolve(import.meta.dirname, '../../web/src/index.ts')}`;
const netEntry = `/@fs${resolve(import.meta.dirname, '../../web/src/net.ts')}`;

/** The scripted head: x swings ±0.3 m with a 1.5 s period, on the shared wall clock (ms since epoch). */
const AMPLITUDE = 0.3;
const PERIOD_MS = 1500;
const scriptX = (epochMs: number): number => AMPLITUDE * Math.sin((2 * Math.PI * epochMs) / PERIOD_MS);
/** Jitter buffer of the receiving room, ms; the latency bound below is stated against it. */
const BUFFER_MS = 50;
/** The clean user's body must follow the script within this lag (buffer, transit, one solve, one frame). */
const MAX_LATENCY_MS = 120;
const RUN_MS = 3000;

interface Sample {
  peer: string;
  at: number;
  headX: number;
  finite: boolean;
  state: string;
}

describe('a room of two pages over BroadcastChannel', () => {
  let server: ViteDevServer;
  let url: string;
  let browser: Browser;
  let context: BrowserContext;
  let sender: Page;
  let receiver: Page;
  const errors: string[] = [];

  beforeAll(async () => {
    ({ server, url } = await startDemoServer());
    browser = await launchChromium();
    // One context: a BroadcastChannel reaches the pages of one origin and storage partition.
    context = await browser.newContext();
    [sender, receiver] = [await context.newPage(), await context.newPage()];
    for (const p of [sender, receiver]) {
      p.on('pageerror', (e) => errors.push(e.message));
      // A plain document of the dev server's origin (not the demo, which would solve on its own).
      await p.goto(`${url}models/manifest.json`, { waitUntil: 'load' });
    }
  });

  afterAll(async () => {
    await context?.close();
    await browser?.close();
    await server?.close();
  });

  it('the remote body follows the scripted poses; a lossy stream still gives a finite body', async () => {
    // Receiver first: the avatar loads, then the room listens and solves every ~16 ms for RUN_MS.
    await receiver.evaluate(`(async ([core, net, bufferMs]) => {
      const lib = await import(core);
      const { AvatarRoom, BroadcastChannelTransport, connectRoom } = await import(net);
      // The room's pace is onnxruntime's: 'auto' would run the first seconds' batches in the slower TypeScript engine.
      const avatar = await lib.FlagAvatar.create({ modelBaseUrl: '/models/', worker: false, numThreads: 1, warmup: 4, backend: 'onnxruntime' });
      const room = new AvatarRoom(avatar, { bufferMs });
      const transport = new BroadcastChannelTransport('e2e', 'bob');
      connectRoom(room, transport);
      window.__room = { room, samples: [], running: true, frames: 0 };
      (async () => {
        while (window.__room.running) {
          // The moment the frame is for: the solve's own duration is not stream latency.
          const at = performance.timeOrigin + performance.now();
          const frame = await room.solveFrame();
          window.__room.frames++;
          for (const b of frame.bodies) {
            const all = [b.pose.joints, b.pose.quaternions, b.pose.worldPose];
            window.__room.samples.push({ peer: b.peer, at, headX: b.pose.joints[45], finite: all.every((a) => Array.from(a).every(Number.isFinite)), state: b.sample.state });
          }
          await new Promise((r) => setTimeout(r, 16));
        }
        transport.close();
        await avatar.dispose();
      })();
    })(${JSON.stringify([coreEntry, netEntry, BUFFER_MS])})`);

    // Sender: alice clean, carol through a deterministic lossy link, both at 60 Hz for RUN_MS.
    await sender.evaluate(`(async ([net, amplitude, periodMs, runMs]) => {
      const { BroadcastChannelTransport, TrackerSender } = await import(net);
      const alice = new TrackerSender(new BroadcastChannelTransport('e2e', 'alice'));
      const carolLink = new BroadcastChannelTransport('e2e', 'carol');
      // A link that loses 20 %, delays 30 % by up to 80 ms (so they arrive out of order) and repeats 5 %.
      let seed = 12345;
      const rand = () => ((seed = (seed * 16807) % 2147483647) / 2147483647);
      const lossy = {
        send(bytes) {
          const r = rand();
          if (r < 0.2) return;
          const copy = bytes.slice();
          if (r < 0.5) setTimeout(() => carolLink.send(copy), rand() * 80);
          else carolLink.send(copy);
          if (rand() < 0.05) carolLink.send(copy);
        },
        onFrame: () => () => {},
        close: () => carolLink.close(),
      };
      const carol = new TrackerSender(lossy);
      const pose = (x, z) => ({
        head: { position: [x, 1.6, z], quaternion: [0, 0, 0, 1] },
        leftHand: { position: [x - 0.25, 1.1, z - 0.3], quaternion: [0, 0, 0, 1] },
        rightHand: { position: [x + 0.25, 1.1, z - 0.3], quaternion: [0, 0, 0, 1] },
      });
      const until = performance.now() + runMs;
      await new Promise((done) => {
        const timer = setInterval(() => {
          const now = performance.now();
          if (now > until) { clearInterval(timer); done(); return; }
          const x = amplitude * Math.sin((2 * Math.PI * (performance.timeOrigin + now)) / periodMs);
          alice.send({ time: now, ...pose(x, -1) });
          carol.send({ time: now, ...pose(-x, -2) });
        }, 1000 / 60);
      });
    })(${JSON.stringify([netEntry, AMPLITUDE, PERIOD_MS, RUN_MS])})`);

    const result = (await receiver.evaluate(`(async () => {
      await new Promise((r) => setTimeout(r, 200));
      window.__room.running = false;
      const s = window.__room.room.stream('carol').stats;
      return { samples: window.__room.samples, frames: window.__room.frames, carol: s, alice: window.__room.room.stream('alice').stats };
    })()`)) as { samples: Sample[]; frames: number; carol: Record<string, number>; alice: Record<string, number> };

    const alice = result.samples.filter((s) => s.peer === 'alice');
    const carol = result.samples.filter((s) => s.peer === 'carol');
    expect(alice.length).toBeGreaterThan(60);
    expect(carol.length).toBeGreaterThan(60);
    expect([...alice, ...carol].every((s) => s.finite)).toBe(true);
    // The lossy link really dropped, reordered and repeated.
    expect(result.carol.missing + result.carol.late).toBeGreaterThan(10);
    expect(result.carol.duplicate + result.carol.late).toBeGreaterThan(0);

    // The lag that best explains the body's head: the script shifted by L ms, L searched over 0..400.
    const steady = alice.slice(Math.floor(alice.length / 5));
    let best = { lag: -1, error: Infinity };
    for (let lag = 0; lag <= 400; lag++) {
      const error = steady.reduce((a, s) => a + Math.abs(s.headX - scriptX(s.at - lag)), 0) / steady.length;
      if (error < best.error) best = { lag, error };
    }
    console.log(`room e2e: body follows the script ${best.lag} ms behind (mean head error there ${(best.error * 1000).toFixed(1)} mm, ${result.frames} receiver frames; carol ${JSON.stringify(result.carol)})`);
    // Within 25 mm of the script there: about 20 ms of its motion at full speed (1.26 m/s), what timer
    // jitter on a busy machine leaves.
    expect(best.error).toBeLessThan(0.025);
    expect(best.lag).toBeGreaterThanOrEqual(BUFFER_MS - 10);
    expect(best.lag).toBeLessThanOrEqual(MAX_LATENCY_MS);
    expect(errors).toEqual([]);
  });
});
