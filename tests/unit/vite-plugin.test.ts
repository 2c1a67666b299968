// flag-avatar/vite on its own: the headers it sets, the model sets it copies, the WebGPU runtime it
// keeps out. (tests/e2e/consumer-app.test.ts checks the same in a real app build and server.)
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, resolve } from 'node:path';
import { afterAll, describe, expect, it } from 'vitest';
import { flagAvatar, modelFiles, WEBGPU_NOT_BUILT } from '../../web/src/vite/index.js';

const MODELS = resolve(import.meta.dirname, '../../public/models');

describe('flagAvatar() Vite plugin', () => {
  const dirs: string[] = [];
  afterAll(() => dirs.forEach((d) => rmSync(d, { recursive: true, force: true })));

  it('sets COOP/COEP for vite and vite preview, keeps headers the app sets, and can be turned off', () => {
    const isolated = { 'Cross-Origin-Opener-Policy': 'same-origin', 'Cross-Origin-Embedder-Policy': 'require-corp' };
    const config = flagAvatar().config({});
    expect(config.server?.headers).toEqual(isolated);
    expect(config.preview?.headers).toEqual(isolated);
    expect(flagAvatar({ crossOriginIsolation: 'credentialless' }).config({}).server?.headers).toEqual({ ...isolated, 'Cross-Origin-Embedder-Policy': 'credentialless' });
    const own = flagAvatar().config({ server: { headers: { 'cross-origin-embedder-policy': 'credentialless', 'X-Other': '1' } } });
    expect(own.server?.headers).toEqual({ 'Cross-Origin-Opener-Policy': 'same-origin', 'cross-origin-embedder-policy': 'credentialless', 'X-Other': '1' });
    const off = flagAvatar({ crossOriginIsolation: false }).config({});
    expect(off.server).toBeUndefined();
    expect(off.preview).toBeUndefined();
    expect(() => flagAvatar({ crossOriginIsolation: 'yes' as never })).toThrow(/options\.crossOriginIsolation/);
  });

  it('copies only the model sets named, the light body unless fullBody, flow_normalize.onnx when asked, and names a wrong set', () => {
    const to = (sets: string[], full = false, likelihood = false) => modelFiles(MODELS, 'assets/models', sets, full, likelihood).map(([, t]) => t).sort();
    expect(to(['default'])).toEqual(['body-web.bin', 'contacts.onnx', 'flow_generate.onnx', 'lra.onnx', 'manifest.json'].map((n) => `assets/models/${n}`));
    expect(to(['default', 'temporal'], false, true)).toEqual(expect.arrayContaining(['assets/models/flow_normalize.onnx', 'assets/models/temporal/flow_normalize.onnx']));
    const both = to(['default', 'temporal'], true);
    expect(both).toContain('assets/models/temporal/temporal.onnx');
    expect(both).toContain('assets/models/body.bin');
    expect(both.some((f) => f.includes('commercial'))).toBe(false);
    // A set alone still gets the body it reads from the folder above.
    expect(to(['commercial'])).toEqual(['body-web.bin', ...['contacts.onnx', 'flow_generate.onnx', 'lra.onnx', 'manifest.json'].map((n) => `commercial/${n}`)].map((n) => `assets/models/${n}`));
    expect(() => to(['defualt'])).toThrow(/options\.models: unknown model set 'defualt'/);
    expect(() => flagAvatar({ models: [] })).toThrow(/options\.models/);
    const empty = mkdtempSync(join(tmpdir(), 'flag-vite-'));
    dirs.push(empty);
    expect(() => modelFiles(empty, 'm', ['temporal'], false)).toThrow(/no model set 'temporal'/);
  });

  it("stubs the library's own WebGPU import (workers too) unless webgpu: true, and leaves the app's alone", () => {
    const plugin = flagAvatar();
    const config = plugin.config({});
    const workerPlugins = config.worker?.plugins?.() as { resolveId(id: string, importer?: string): string | null }[];
    expect(workerPlugins).toHaveLength(1);
    // This source file stands in for the package's dist/ here: its folder is the plugin's own.
    const own = resolve(import.meta.dirname, '../../web/src/vite/chunk.js');
    const app = resolve(import.meta.dirname, '../../web/demo/main.ts');
    for (const resolver of [plugin, workerPlugins[0]]) {
      const id = resolver.resolveId('onnxruntime-web/webgpu', own);
      expect(id).toMatch(/no-webgpu/);
      expect(resolver.resolveId('onnxruntime-web/webgpu', app)).toBeNull();
      expect(resolver.resolveId('onnxruntime-web/wasm', own)).toBeNull();
    }
    expect(plugin.load(plugin.resolveId('onnxruntime-web/webgpu', own)!)).toContain(JSON.stringify(WEBGPU_NOT_BUILT));
    const gpu = flagAvatar({ webgpu: true });
    expect(gpu.resolveId('onnxruntime-web/webgpu', own)).toBeNull();
    expect(gpu.config({}).worker?.plugins).toBeUndefined();
    // The app's own worker plugins run first.
    const mine = { name: 'mine' };
    expect(flagAvatar().config({ worker: { plugins: () => [mine] } }).worker?.plugins?.()[0]).toBe(mine);
  });
});
