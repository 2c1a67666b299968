// Assets fetched once per page: the in-page copy of model files, and onnxruntime's WASM in the Cache API.
import { readFileSync } from 'node:fs';
import { createServer, type Server } from 'node:http';
import { join, resolve } from 'node:path';
import { afterAll, beforeAll, describe, expect, it } from 'vitest';
import { fetchOnce, forgetFetched } from '../../web/src/loading/index.js';
import { WASM_CACHE_PREFIX, withCachedWasm } from '../../web/src/runtime/index.js';
import { FlagAvatar } from '../../web/src/index.js';

const MODEL_DIR = resolve(import.meta.dirname, '../../public/models');

describe('fetchOnce', () => {
  let server: Server;
  let base = '';
  const hits = new Map<string, number>();
  const cancelled: string[] = [];

  beforeAll(async () => {
    server = createServer((req, res) => {
      const path = req.url ?? '/';
      hits.set(path, (hits.get(path) ?? 0) + 1);
      if (path.startsWith('/stall')) {
        res.writeHead(200, { 'Content-Length': 100 });
        res.write('x');
        req.on('close', () => cancelled.push(path));
        return;
      }
      if (path.startsWith('/missing')) {
        res.writeHead(404).end();
        return;
      }
      res.writeHead(200, { 'Content-Type': 'application/octet-stream' }).end(Buffer.from([1, 2, 3, hits.get(path)!]));
    });
    await new Promise<void>((done) => server.listen(0, '127.0.0.1', done));
    const address = server.address();
    base = `http://127.0.0.1:${typeof address === 'object' && address ? address.port : 0}`;
  });

  afterAll(async () => {
    await new Promise((done) => server.close(done));
  });

  it('downloads once and gives every caller its own copy', async () => {
    const [a, b] = await Promise.all([fetchOnce(`${base}/a`), fetchOnce(`${base}/a`)]);
    const c = await fetchOnce(`${base}/a`);
    expect(hits.get('/a')).toBe(1);
    expect(Array.from(a)).toEqual([1, 2, 3, 1]);
    expect(Array.from(c)).toEqual([1, 2, 3, 1]);
    a[0] = 99;
    expect(b[0]).toBe(1);
    // A copy transferred away (as to a worker) leaves the kept bytes whole.
    structuredClone(c, { transfer: [c.buffer] });
    expect(Array.from(await fetchOnce(`${base}/a`))).toEqual([1, 2, 3, 1]);
    forgetFetched(`${base}/a`);
    expect(Array.from(await fetchOnce(`${base}/a`))).toEqual([1, 2, 3, 2]);
  });

  it('keeps no failure: the next call asks again', async () => {
    await expect(fetchOnce(`${base}/missing`)).rejects.toThrow(/HTTP 404/);
    await expect(fetchOnce(`${base}/missing`)).rejects.toThrow(/HTTP 404/);
    expect(hits.get('/missing')).toBe(2);
  });

  it('one caller giving up leaves the download to the others; the last one cancels it', async () => {
    const first = new AbortController();
    const second = new AbortController();
    const a = fetchOnce(`${base}/stall-1`, first.signal);
    const b = fetchOnce(`${base}/stall-1`, second.signal);
    await new Promise((r) => setTimeout(r, 100));
    first.abort(new Error('first gave up'));
    await expect(a).rejects.toThrow('first gave up');
    await new Promise((r) => setTimeout(r, 100));
    expect(cancelled).not.toContain('/stall-1');
    second.abort(new Error('second gave up'));
    await expect(b).rejects.toThrow('second gave up');
    await expect.poll(() => cancelled).toContain('/stall-1');
    expect(hits.get('/stall-1')).toBe(1);
  });

  it('an aborted signal rejects at once', async () => {
    const signal = AbortSignal.abort(new Error('already'));
    await expect(fetchOnce(`${base}/b`, signal)).rejects.toThrow('already');
    expect(hits.has('/b')).toBe(false);
  });

  it('a second FlagAvatar.create() from the same server downloads nothing', async () => {
    const files = createServer((req, res) => {
      const path = req.url ?? '/';
      hits.set(`models${path}`, (hits.get(`models${path}`) ?? 0) + 1);
      let body: Buffer;
      try {
        body = readFileSync(join(MODEL_DIR, path));
      } catch {
        res.writeHead(404).end();
        return;
      }
      res.writeHead(200).end(body);
    });
    await new Promise<void>((done) => files.listen(0, '127.0.0.1', done));
    const address = files.address();
    const modelBaseUrl = `http://127.0.0.1:${typeof address === 'object' && address ? address.port : 0}/`;
    try {
      const one = await FlagAvatar.create({ modelBaseUrl, warmup: 0 });
      const counted = () => [...hits].filter(([k]) => k.startsWith('models/')).reduce((s, [, n]) => s + n, 0);
      const before = counted();
      expect(before).toBe(5); // manifest, lra, flow_generate, the contact net, body-web.bin: not flow_normalize
      const two = await FlagAvatar.create({ modelBaseUrl, warmup: 0 });
      expect(counted()).toBe(before);
      const input = { head: { position: [0, 1.6, 0], quaternion: [0, 0, 0, 1] }, leftHand: null, rightHand: null } as const;
      const [r1, r2] = [await one.solve(input), await two.solve(input)];
      expect(r1.status === 'ok' && r2.status === 'ok' && Array.from(r1.joints)).toEqual(r2.status === 'ok' && Array.from(r2.joints));
      // flow_normalize.onnx on the first logLikelihood(), once for both avatars and every later call.
      const pose = r1.status === 'ok' ? r1.pose : new Float32Array(66);
      const lls = [await one.logLikelihood(pose, input), await two.logLikelihood(pose, input), await one.logLikelihood(pose, input)];
      expect(lls.every((x) => Number.isFinite(x) && Math.abs(x - lls[0]) <= 1e-3 * Math.max(1, Math.abs(lls[0])))).toBe(true);
      expect(counted()).toBe(before + 1);
      await Promise.all([one.dispose(), two.dispose()]);
    } finally {
      await new Promise((done) => files.close(done));
    }
  }, 60_000);
});

/** A CacheStorage in memory, enough of it for withCachedWasm. */
function memoryCaches(): CacheStorage & { store: Map<string, Map<string, Response>> } {
  const store = new Map<string, Map<string, Response>>();
  const open = async (name: string): Promise<Cache> => {
    if (!store.has(name)) store.set(name, new Map());
    const entries = store.get(name)!;
    return {
      match: async (url: string) => entries.get(url)?.clone(),
      put: async (url: string, response: Response) => {
        entries.set(url, new Response(await response.arrayBuffer(), { status: response.status, headers: response.headers }));
      },
    } as unknown as Cache;
  };
  return {
    store,
    open,
    keys: async () => [...store.keys()],
    delete: async (name: string) => store.delete(name),
    has: async (name: string) => store.has(name),
    match: async () => undefined,
  } as unknown as CacheStorage & { store: Map<string, Map<string, Response>> };
}

describe('withCachedWasm', () => {
  const scope = globalThis as unknown as { caches?: CacheStorage; fetch: typeof fetch };
  const realFetch = scope.fetch;
  let network: string[];
  // What the browser's HTTP cache holds (a private window's holds no 15 MB entry), and who asked it.
  const httpCache = new Set<string>();
  const probes: string[] = [];
  const wasmResponse = () => new Response(new Uint8Array([0, 97, 115, 109]), { status: 200, headers: { 'Content-Type': 'application/wasm' } });

  beforeAll(() => {
    network = [];
    scope.fetch = (async (input: RequestInfo | URL, init?: RequestInit) => {
      const url = typeof input === 'string' ? input : input instanceof URL ? input.href : input.url;
      if (init?.cache === 'only-if-cached') {
        probes.push(url);
        return httpCache.has(url) ? new Response(new Uint8Array([1]), { status: 200 }) : new Response(null, { status: 504 });
      }
      network.push(url);
      return wasmResponse();
    }) as typeof fetch;
  });

  afterAll(() => {
    scope.fetch = realFetch;
    delete scope.caches;
  });

  it('serves the runtime WASM from the Cache API after the first start, passes other requests through, restores fetch', async () => {
    const caches = memoryCaches();
    scope.caches = caches;
    const fake = scope.fetch;
    const wasm = 'https://app.example/assets/ort-wasm-simd-threaded-AbC123.wasm';
    const load = () => withCachedWasm('1.2.3', async () => {
      const bytes = new Uint8Array(await (await fetch(wasm)).arrayBuffer());
      await fetch('https://app.example/assets/models/lra.onnx');
      return bytes;
    });
    expect(Array.from(await load())).toEqual([0, 97, 115, 109]);
    expect(scope.fetch).toBe(fake);
    await expect.poll(() => caches.store.get(`${WASM_CACHE_PREFIX}1.2.3`)?.has(wasm)).toBe(true);
    expect(Array.from(await load())).toEqual([0, 97, 115, 109]);
    // The WASM crossed the network once; the model request went through both times.
    expect(network.filter((u) => u === wasm)).toHaveLength(1);
    expect(network.filter((u) => u.endsWith('lra.onnx'))).toHaveLength(2);
    // Outside a start, nothing is intercepted.
    await fetch(wasm);
    expect(network.filter((u) => u === wasm)).toHaveLength(2);
  });

  it("on a return, takes the HTTP cache's copy of a content-hashed WASM (the browser keeps its compiled code), else the kept one", async () => {
    const caches = memoryCaches();
    scope.caches = caches;
    const hashed = 'https://app.example/assets/ort-wasm-simd-threaded-ZZ9a_b.wasm';
    const plain = 'https://app.example/node_modules/onnxruntime-web/dist/ort-wasm-simd-threaded.wasm';
    const load = (url: string) => withCachedWasm('1.2.3', async () => Array.from(new Uint8Array(await (await fetch(url)).arrayBuffer())));
    const before = network.length;
    probes.length = 0;
    // The first time nothing is asked of the HTTP cache (a miss would log an error in the console).
    expect(await load(hashed)).toEqual([0, 97, 115, 109]);
    expect(await load(plain)).toEqual([0, 97, 115, 109]);
    expect(probes).toEqual([]);
    expect(network.slice(before)).toEqual([hashed, plain]);
    await expect.poll(() => caches.store.get(`${WASM_CACHE_PREFIX}1.2.3`)?.size).toBe(2);
    // A private window: the HTTP cache lost it, the kept copy serves.
    expect(await load(hashed)).toEqual([0, 97, 115, 109]);
    expect(probes).toEqual([hashed]);
    // A profile on disk: the HTTP cache has it, and its copy is the one used.
    httpCache.add(hashed);
    expect(await load(hashed)).toEqual([1]);
    // A fixed name may hold another version's file in the HTTP cache: only the versioned kept copy counts.
    httpCache.add(plain);
    expect(await load(plain)).toEqual([0, 97, 115, 109]);
    expect(probes).toEqual([hashed, hashed]);
    expect(network.length).toBe(before + 2);
  });

  it('a runtime upgrade starts a fresh cache and drops the old one', async () => {
    const caches = memoryCaches();
    scope.caches = caches;
    await withCachedWasm('1.0.0', async () => fetch('https://x.example/ort-wasm-simd-threaded.wasm'));
    await expect.poll(() => caches.store.has(`${WASM_CACHE_PREFIX}1.0.0`)).toBe(true);
    await withCachedWasm('2.0.0', async () => fetch('https://x.example/ort-wasm-simd-threaded.wasm'));
    await expect.poll(() => [...caches.store.keys()]).toEqual([`${WASM_CACHE_PREFIX}2.0.0`]);
  });

  it('a Cache API that fails falls back to the network', async () => {
    scope.caches = { open: async () => Promise.reject(new Error('quota')), keys: async () => [] } as unknown as CacheStorage;
    const before = network.length;
    const res = await withCachedWasm('1.2.3', async () => fetch('https://x.example/ort-wasm-simd-threaded.jsep.wasm'));
    expect(res.ok).toBe(true);
    expect(network.length).toBe(before + 1);
  });
});
