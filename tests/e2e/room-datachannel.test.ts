// DataChannelTransport between two pages of one browser: an RTCDataChannel (unordered, no
// retransmits) signalled over a BroadcastChannel, frames from one page's TrackerSender solved by the
// other page's AvatarRoom.
import { resolve } from 'node:path';
import { type Browser, type BrowserContext, chromium, type Page } from 'playwright-core';
import type { ViteDevServer } from 'vite';
import { afterAll, beforeAll, describe, expect, it } from 'vitest';
import { startDemoServer } from './support/server.js';

const coreEntry = `/@fs${resolve(import.meta.dirname, '../../web/src/index.ts')}`;
const netEntry = `/@fs${resolve(import.meta.dirname, '../../web/src/net.ts')}`;

// Each page: a peer connection whose offer/answer and ICE candidates go over a BroadcastChannel.
const PEER = `
window.__connect = (role) => new Promise((done, fail) => {
  const signal = new BroadcastChannel('e2e-signal');
  const pc = new RTCPeerConnection({ iceServers: [] });
  const post = (m) => signal.postMessage({ from: role, ...m });
  pc.onicecandidate = (e) => e.candidate && post({ candidate: e.candidate.toJSON() });
  signal.onmessage = async ({ data }) => {
    if (data.from === role) return;
    try {
      if (data.sdp) {
        await pc.setRemoteDescription(data.sdp);
        if (data.sdp.type === 'offer') {
          await pc.setLocalDescription(await pc.createAnswer());
          post({ sdp: pc.localDescription.toJSON() });
        }
      } else if (data.candidate) await pc.addIceCandidate(data.candidate);
    } catch (e) { fail(e); }
  };
  if (role === 'offer') {
    const channel = pc.createDataChannel('flag-avatar', { ordered: false, maxRetransmits: 0 });
    channel.onopen = () => done({ pc, channel, settings: { ordered: channel.ordered, maxRetransmits: channel.maxRetransmits } });
    pc.createOffer().then((o) => pc.setLocalDescription(o)).then(() => post({ sdp: pc.localDescription.toJSON() }), fail);
  } else {
    pc.ondatachannel = ({ channel }) => { channel.onopen = () => done({ pc, channel }); if (channel.readyState === 'open') done({ pc, channel }); };
  }
  setTimeout(() => fail(new Error('data channel did not open in 20 s')), 20000);
});`;

describe('DataChannelTransport between two pages', () => {
  let server: ViteDevServer;
  let url: string;
  let browser: Browser;
  let context: BrowserContext;
  let sender: Page;
  let receiver: Page;
  const errors: string[] = [];

  beforeAll(async () => {
    ({ server, url } = await startDemoServer());
    // Host candidates as plain addresses: the pages connect over loopback without mDNS.
    browser = await chromium.launch({
      executablePath: process.env.CHROMIUM_PATH ?? '/usr/bin/chromium',
      headless: true,
      args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update', '--disable-features=WebRtcHideLocalIpsWithMdns'],
    });
    context = await browser.newContext();
    [sender, receiver] = [await context.newPage(), await context.newPage()];
    for (const p of [sender, receiver]) {
      p.on('pageerror', (e) => errors.push(e.message));
      await p.goto(`${url}models/manifest.json`, { waitUntil: 'load' });
      await p.evaluate(PEER);
    }
  });

  afterAll(async () => {
    await context?.close();
    await browser?.close();
    await server?.close();
  });

  it('carries tracker frames over an unordered, unreliable channel into the other page', async () => {
    // Both ends at once: the answer side must listen before the offer goes out.
    const answered = receiver.evaluate(`(async ([core, net]) => {
      const connected = window.__connect('answer');
      const lib = await import(core);
      const { AvatarRoom, DataChannelTransport, connectRoom } = await import(net);
      // The room's pace is onnxruntime's: 'auto' would run the first seconds' batches in the slower TypeScript engine.
      const avatar = await lib.FlagAvatar.create({ modelBaseUrl: '/models/', worker: false, numThreads: 1, warmup: 2, backend: 'onnxruntime' });
      const { channel } = await connected;
      const room = new AvatarRoom(avatar, { bufferMs: 50 });
      connectRoom(room, new DataChannelTransport(channel, 'alice'));
      window.__rx = { room, avatar, bodies: [] };
      return { ordered: channel.ordered, maxRetransmits: channel.maxRetransmits };
    })(${JSON.stringify([coreEntry, netEntry])})`);
    await new Promise((r) => setTimeout(r, 300));
    const offered = (await sender.evaluate(`(async ([net]) => {
      const { DataChannelTransport, TrackerSender } = await import(net);
      const { channel, settings } = await window.__connect('offer');
      window.__tx = new TrackerSender(new DataChannelTransport(channel, 'bob'));
      return settings;
    })(${JSON.stringify([netEntry])})`)) as { ordered: boolean; maxRetransmits: number };
    const channelSettings = (await answered) as { ordered: boolean; maxRetransmits: number };
    expect(offered).toEqual({ ordered: false, maxRetransmits: 0 });
    expect(channelSettings).toEqual({ ordered: false, maxRetransmits: 0 });

    // One second of frames at 60 Hz, the head walking along x; the receiver solves as they come.
    const [, rx] = await Promise.all([
      sender.evaluate(`(async () => {
        const t0 = performance.now();
        while (performance.now() - t0 < 1000) {
          const now = performance.now();
          const x = (now - t0) / 1000;
          window.__tx.send({ time: now, head: { position: [x, 1.6, -1], quaternion: [0, 0, 0, 1] }, leftHand: { position: [x - 0.25, 1.1, -1.3], quaternion: [0, 0, 0, 1] }, rightHand: null });
          await new Promise((r) => setTimeout(r, 1000 / 60));
        }
      })()`),
      receiver.evaluate(`(async () => {
        const t0 = performance.now();
        const out = [];
        while (performance.now() - t0 < 1400) {
          const { bodies } = await window.__rx.room.solveFrame();
          for (const b of bodies) out.push({ headX: b.pose.joints[45], sampleX: b.sample.head.position[0], finite: Array.from(b.pose.joints).every(Number.isFinite), rightHand: b.sample.rightHand });
          await new Promise((r) => setTimeout(r, 16));
        }
        const stats = window.__rx.room.stream('alice').stats;
        await window.__rx.avatar.dispose();
        return { out, stats };
      })()`),
    ]);
    const { out, stats } = rx as { out: { headX: number; sampleX: number; finite: boolean; rightHand: unknown }[]; stats: Record<string, number> };
    expect(stats.accepted).toBeGreaterThan(40);
    expect(stats.malformed).toBe(0);
    expect(out.length).toBeGreaterThan(30);
    expect(out.every((o) => o.finite && o.rightHand === null)).toBe(true);
    for (const o of out) expect(Math.abs(o.headX - o.sampleX)).toBeLessThan(1e-3);
    // The head walked from 0 to about 1 m; the last bodies shown are far along it.
    expect(Math.max(...out.map((o) => o.headX))).toBeGreaterThan(0.8);
    expect(errors).toEqual([]);
  });
});
