// The package in a real app: packed, installed into a Vite + three.js app, production-built and served
// cross-origin isolated, then loaded in Chromium with the default thread count, worker on and off. The
// same install also serves a plain <script type="module"> page with no bundler.
import { readFileSync, statSync } from 'node:fs';
import { join } from 'node:path';
import type { Browser, Page } from 'playwright-core';
import { createServer, preview } from 'vite';
import { afterAll, beforeAll, describe, expect, it } from 'vitest';
import { launchChromium } from './support/browser.js';
import { buildConsumerApp, type ConsumerApp, listFiles } from './support/consumer.js';
import { type StaticServer, serveStatic } from './support/static-server.js';

interface PageState {
  done: boolean;
  error: string | null;
  usesWorker?: boolean | null;
  numThreads: number | null;
  ok: number;
  finite: boolean;
  headError: number;
  repeatOk?: boolean | null;
}

describe('the packed library in a production app', () => {
  let app: ConsumerApp;
  let browser: Browser;
  let built: StaticServer;
  let installed: StaticServer;
  /** Build-relative path of the one chunk holding onnxruntime-web (its thread workers load it). */
  let runtimeChunks: string[];

  beforeAll(async () => {
    app = await buildConsumerApp();
    runtimeChunks = listFiles(app.dist).filter((f) => f.endsWith('.js') && readFileSync(join(app.dist, f), 'utf8').includes('initializeWebAssembly'));
    built = await serveStatic(app.dist);
    installed = await serveStatic(app.dir);
    browser = await launchChromium();
  }, 600_000);

  afterAll(async () => {
    await browser?.close();
    await built?.close();
    await installed?.close();
  });

  async function load(url: string, beforeDone?: (page: Page) => Promise<void>): Promise<{ state: PageState; errors: string[]; isolated: boolean }> {
    const page = await browser.newPage();
    const errors: string[] = [];
    page.on('console', (m) => {
      if (m.type() === 'error') errors.push(m.text());
    });
    page.on('pageerror', (e) => errors.push(e.message));
    // The page reports when it is done; on a busy machine its load event alone can take tens of seconds.
    await page.goto(url, { waitUntil: 'commit' });
    if (beforeDone) await beforeDone(page);
    await page.waitForFunction(() => (window as unknown as { __consumer?: PageState }).__consumer?.done === true, undefined, { timeout: 180_000 });
    const state = (await page.evaluate(() => (window as unknown as { __consumer: PageState }).__consumer)) as PageState;
    const isolated = await page.evaluate(() => crossOriginIsolated);
    await page.close();
    return { state, errors, isolated };
  }

  it('ships the WASM-only runtime in one chunk, not in the entry, and the default models where create() looks', () => {
    const files = listFiles(app.dist);
    // No WebGPU runtime (its asyncify WASM) without flagAvatar({ webgpu: true }): one WASM, the plain one.
    const wasm = files.filter((f) => f.endsWith('.wasm'));
    expect(wasm).toEqual([expect.stringMatching(/^assets\/ort-wasm-simd-threaded-[\w-]+\.wasm$/)]);
    expect(statSync(join(app.dist, wasm[0])).size).toBeLessThan(16e6);
    expect(files.filter((f) => /webgpu/.test(f) && !f.includes('no-webgpu'))).toEqual([]);
    // Only the model set the app names (the default one), the light body only, and no flow_normalize.onnx
    // (only logLikelihood() reads it: flagAvatar({ likelihood: true })).
    expect(files.filter((f) => f.startsWith('assets/models/')).sort()).toEqual(
      ['body-web.bin', 'contacts.onnx', 'flow_generate.onnx', 'lra.onnx', 'manifest.json'].map((n) => `assets/models/${n}`),
    );
    expect(files.reduce((a, f) => a + statSync(join(app.dist, f)).size, 0)).toBeLessThan(20e6);
    const entry = readFileSync(join(app.dist, 'index.html'), 'utf8').match(/src="\/([^"]+\.js)"/)?.[1];
    expect(entry).toBeDefined();
    expect(runtimeChunks).not.toContain(entry);
    for (const name of ['manifest.json', 'lra.onnx', 'flow_generate.onnx', 'contacts.onnx', 'body-web.bin']) {
      expect(files).toContain(`assets/models/${name}`);
    }
  });

  for (const worker of [false, true]) {
    it(`solves with threads, worker ${worker ? 'on' : 'off'}`, async () => {
      const from = built.log.length;
      const { state, errors, isolated } = await load(`${built.url}?worker=${worker ? 1 : 0}`);
      expect(state.error).toBeNull();
      expect(isolated).toBe(true);
      expect(state.usesWorker).toBe(worker);
      expect(state.ok).toBeGreaterThan(0);
      expect(state.finite).toBe(true);
      expect(state.headError).toBeLessThan(1e-4);
      expect(state.numThreads).toBeGreaterThan(1);
      const fetched = built.log.slice(from).filter((r) => r.status === 200);
      // Every WASM thread is a worker loading the runtime's chunk: the page's (or worker's) import plus one per extra thread.
      const runtimeLoads = fetched.filter((r) => runtimeChunks.includes(r.path.slice(1)));
      expect([...new Set(runtimeLoads.map((r) => r.path))]).toHaveLength(1);
      expect(runtimeLoads).toHaveLength(state.numThreads!);
      const wasm = fetched.filter((r) => r.path.endsWith('.wasm'));
      expect(wasm.map((r) => r.path)).toEqual([expect.stringMatching(/\/ort-wasm-simd-threaded-[\w-]+\.wasm$/)]);
      expect(wasm[0].bytes).toBeLessThan(16e6);
      expect(errors).toEqual([]);
    }, 300_000);
  }

  for (const worker of [false, true]) {
    it(`a second create() in the page downloads no model and no WASM, worker ${worker ? 'on' : 'off'}`, async () => {
      // `built` sends Cache-Control: no-store, so the HTTP cache cannot be what saves the downloads.
      let from = 0;
      const { state, errors } = await load(`${built.url}?worker=${worker ? 1 : 0}&repeat=1`, async (page) => {
        await page.waitForFunction(() => (window as unknown as { __consumer?: { ready: boolean } }).__consumer?.ready === true, undefined, { timeout: 180_000 });
        from = built.log.length;
        await page.evaluate(() => (window as unknown as { __consumerGo: () => void }).__consumerGo());
      });
      expect(state.error).toBeNull();
      expect(state.repeatOk).toBe(true);
      // The models come from the page's copy, the WASM from the Cache API (a new worker's chunks are refetched: no-store).
      const again = built.log.slice(from).filter((r) => r.status === 200 && !r.path.endsWith('.js'));
      expect(again).toEqual([]);
      // A new worker first asks the HTTP cache for the WASM (its compiled code is kept there); this
      // private context's in-memory cache has none, which Chromium logs (docs/api.md says so).
      expect(errors.filter((e) => !e.includes('net::ERR_CACHE_MISS'))).toEqual([]);
      expect(errors.length).toBeLessThanOrEqual(worker ? 1 : 0);
    }, 300_000);
  }

  it('the Vite plugin serves vite and vite preview cross-origin isolated; crossOriginIsolation: false leaves it to the app', async () => {
    const headersOf = async (url: string) => {
      const res = await fetch(url);
      await res.arrayBuffer();
      return { coop: res.headers.get('cross-origin-opener-policy'), coep: res.headers.get('cross-origin-embedder-policy') };
    };
    const configFile = join(app.dir, 'vite.config.js');
    const server = await preview({ root: app.dir, configFile, logLevel: 'silent', build: { outDir: app.dist }, preview: { port: 0, host: '127.0.0.1' } });
    try {
      expect(await headersOf(server.resolvedUrls!.local[0])).toEqual({ coop: 'same-origin', coep: 'require-corp' });
    } finally {
      await server.close();
    }
    const dev = await createServer({ root: app.dir, configFile, logLevel: 'silent', server: { port: 0, host: '127.0.0.1' } });
    await dev.listen();
    try {
      expect(await headersOf(dev.resolvedUrls!.local[0])).toEqual({ coop: 'same-origin', coep: 'require-corp' });
    } finally {
      await dev.close();
    }
    const { flagAvatar } = (await import(join(app.dir, 'node_modules/flag-avatar/dist/vite.js'))) as typeof import('../../web/src/vite/index.js');
    const off = await preview({ root: app.dir, configFile: false, plugins: [flagAvatar({ crossOriginIsolation: false })], logLevel: 'silent', build: { outDir: app.dist }, preview: { port: 0, host: '127.0.0.1' } });
    try {
      expect(await headersOf(off.resolvedUrls!.local[0])).toEqual({ coop: null, coep: null });
    } finally {
      await off.close();
    }
  }, 120_000);

  it('runs from a plain module page with an import map, no bundler, threads on', async () => {
    const from = installed.log.length;
    const { state, errors, isolated } = await load(`${installed.url}plain.html`);
    expect(state.error).toBeNull();
    expect(isolated).toBe(true);
    expect(state.ok).toBe(1);
    expect(state.finite).toBe(true);
    expect(state.headError).toBeLessThan(1e-4);
    expect(state.numThreads).toBeGreaterThan(1);
    const models = installed.log.slice(from).filter((r) => r.path.startsWith('/node_modules/flag-avatar/dist/models/') && r.status === 200);
    // The set's contact net comes with the other model files (feet: 'plant' reads it on the page); not
    // flow_normalize.onnx, which waits for a logLikelihood().
    expect(models.map((r) => r.path.split('/').pop()).sort()).toEqual(['body-web.bin', 'contacts.onnx', 'flow_generate.onnx', 'lra.onnx', 'manifest.json']);
    expect(errors).toEqual([]);
  }, 300_000);
});
