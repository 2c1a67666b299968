// create() against servers that misbehave: stalled, slow, truncated, HTML instead of the assets. It
// always settles: a typed error naming the URL or the stage that stalled, and stalled downloads are
// cancelled, not left open.
import { readFileSync } from 'node:fs';
import { createServer, type IncomingMessage, type Server, type ServerResponse } from 'node:http';
import { join } from 'node:path';
import { afterAll, beforeAll, describe, expect, it, vi } from 'vitest';
import { Engine } from '../../web/src/runtime/engine.js';
import { FlagAvatar, FlagInputError, FlagLoadError, FlagTimeoutError } from '../../web/src/index.js';
import { createRejection, modelBaseUrl, modelsDir } from './avatar-helpers.js';

const HTML = '<!doctype html><html><head><title>app</title></head><body><div id="app"></div></body></html>';
const asset = (name: string): Buffer => readFileSync(join(modelsDir, name));

/** Requests the server left unanswered that the client then closed. */
const cancelled: string[] = [];
const stalled = new Set<ServerResponse>();

function stall(req: IncomingMessage, res: ServerResponse, body?: Buffer): void {
  stalled.add(res);
  if (body) {
    // Headers and the first part of the body, then nothing.
    res.writeHead(200, { 'Content-Type': 'application/octet-stream', 'Content-Length': body.length });
    res.write(body.subarray(0, body.length >> 2));
  }
  res.on('close', () => {
    if (!res.writableFinished) cancelled.push(req.url ?? '');
  });
}

// /<mode>/<file>: how each kind of bad server answers.
function handle(req: IncomingMessage, res: ServerResponse): void {
  const [, mode, file] = new URL(req.url ?? '/', 'http://x').pathname.split('/');
  const send = (body: Buffer | string, type = 'application/octet-stream'): void => {
    res.writeHead(200, { 'Content-Type': type }).end(body);
  };
  switch (mode) {
    case 'spa': // every path answered with the app's page, as dev servers and SPA hosts do
      return send(HTML, 'text/html; charset=utf-8');
    case 'html-untyped': // the page again, but without a content type
      return send(HTML);
    case 'html-models': // the real manifest, HTML for everything else
      return file === 'manifest.json' ? send(asset(file), 'application/json') : send(HTML, 'text/html');
    case 'stall-manifest':
      return stall(req, res);
    case 'stall-assets':
      return file === 'manifest.json' ? send(asset(file), 'application/json') : stall(req, res, asset(file));
    case 'truncated': {
      // Content-Length of the whole file, then the connection drops halfway.
      const body = asset(file);
      if (file === 'manifest.json') return send(body, 'application/json');
      res.writeHead(200, { 'Content-Type': 'application/octet-stream', 'Content-Length': body.length });
      res.write(body.subarray(0, body.length >> 1), () => res.destroy());
      return;
    }
    case 'slow': {
      // 64 KiB every 5 ms: a slow link that still finishes.
      const body = asset(file);
      res.writeHead(200, { 'Content-Type': 'application/octet-stream', 'Content-Length': body.length });
      let at = 0;
      const next = () => {
        if (res.destroyed) return;
        const end = Math.min(body.length, at + 65536);
        res.write(body.subarray(at, end));
        at = end;
        if (at < body.length) setTimeout(next, 5);
        else res.end();
      };
      return next();
    }
    default:
      res.writeHead(404).end('not found');
      return;
  }
}

describe('FlagAvatar.create with misbehaving servers', () => {
  let server: Server;
  let base = '';

  beforeAll(async () => {
    server = createServer(handle);
    await new Promise<void>((r) => server.listen(0, '127.0.0.1', r));
    const addr = server.address();
    base = `http://127.0.0.1:${typeof addr === 'object' && addr ? addr.port : 0}/`;
  });

  afterAll(async () => {
    for (const res of stalled) res.destroy();
    await new Promise((r) => server?.close(r));
  });

  const failure = (options: Parameters<typeof FlagAvatar.create>[0]): Promise<Error> => createRejection(options, Error);

  it('HTML for manifest.json (a wrong modelBaseUrl): says so and what to do', async () => {
    for (const mode of ['spa', 'html-untyped']) {
      const e = await failure({ modelBaseUrl: `${base}${mode}/` });
      expect(e).toBeInstanceOf(FlagLoadError);
      expect((e as FlagLoadError).url).toBe(`${base}${mode}/manifest.json`);
      expect(e.message).toMatch(/got an HTML page/);
      expect(e.message).toMatch(/modelBaseUrl does not point at the models folder/);
      expect(e.message).toMatch(/flag-avatar\/vite/);
    }
  });

  it('HTML for a model, even unverified: FlagLoadError naming that model', async () => {
    const e = await failure({ modelBaseUrl: `${base}html-models/`, verifyIntegrity: false });
    expect(e).toBeInstanceOf(FlagLoadError);
    expect((e as FlagLoadError).url).toMatch(/html-models\/(lra|flow_generate|flow_normalize)\.onnx$|body-web\.bin$/);
    expect(e.message).toMatch(/got an HTML page/);
  });

  it('a download cut off halfway: FlagLoadError, not a hang', async () => {
    const e = await failure({ modelBaseUrl: `${base}truncated/` });
    expect(e).toBeInstanceOf(FlagLoadError);
    expect(e.message).toMatch(/download interrupted|size mismatch/);
  });

  it('a stalled manifest: FlagTimeoutError in stage manifest, the request cancelled', async () => {
    const t0 = performance.now();
    const e = await failure({ modelBaseUrl: `${base}stall-manifest/`, timeoutMs: 300 });
    expect(performance.now() - t0).toBeLessThan(5000);
    expect(e).toBeInstanceOf(FlagTimeoutError);
    expect(e).toMatchObject({ name: 'FlagTimeoutError', stage: 'manifest', timeoutMs: 300 });
    expect(e.message).toMatch(/stage 'manifest'/);
    await vi.waitFor(() => expect(cancelled).toContain('/stall-manifest/manifest.json'), { timeout: 2000 });
  });

  it('assets that stop mid-download: FlagTimeoutError in stage assets, every download cancelled', async () => {
    const e = await failure({ modelBaseUrl: `${base}stall-assets/`, timeoutMs: 500 });
    expect(e).toMatchObject({ name: 'FlagTimeoutError', stage: 'assets' });
    await vi.waitFor(
      () => expect(cancelled.filter((u) => u.startsWith('/stall-assets/')).sort()).toEqual(
        ['/stall-assets/body-web.bin', '/stall-assets/contacts.onnx', '/stall-assets/flow_generate.onnx', '/stall-assets/lra.onnx'],
      ),
      { timeout: 2000 },
    );
  });

  it('a slow server that finishes: loads and solves', async () => {
    const avatar = await FlagAvatar.create({ modelBaseUrl: `${base}slow/`, warmup: 0 });
    const r = await avatar.solve({ head: { position: [0, 1.6, 0], quaternion: [0, 0, 0, 1] }, leftHand: null, rightHand: null });
    expect(r.status).toBe('ok');
    await avatar.dispose();
  });

  it.each([
    ['timeoutMs', { timeoutMs: 0 }],
    ['timeoutMs', { timeoutMs: -5 }],
    ['timeoutMs', { timeoutMs: Number.NaN }],
    ['timeoutMs', { timeoutMs: '1000' as unknown as number }],
    ['warmup', { warmup: -1 }],
    ['warmup', { warmup: 2.5 }],
    ['warmup', { warmup: 1e6 }],
  ])('rejects a bad options.%s before loading anything', async (field, options) => {
    const e = await failure({ modelBaseUrl, ...options });
    expect(e).toBeInstanceOf(FlagInputError);
    expect((e as FlagInputError).field).toBe(`options.${field}`);
  });

  it('warms up with as many solves as asked, before create() resolves', async () => {
    const spy = vi.spyOn(Engine.prototype, 'solve');
    try {
      const avatar = await FlagAvatar.create({ modelBaseUrl, warmup: 3 });
      expect(spy).toHaveBeenCalledTimes(3);
      await avatar.dispose();
      spy.mockClear();
      const cold = await FlagAvatar.create({ modelBaseUrl, warmup: 0 });
      expect(spy).not.toHaveBeenCalled();
      await cold.dispose();
    } finally {
      spy.mockRestore();
    }
  });
});
