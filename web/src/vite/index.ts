// `flag-avatar/vite`: the Vite settings an app needs for the library, as one plugin. It copies the model
// sets the app names into the build where the library looks by default (flow_normalize.onnx, which only
// logLikelihood() reads, when asked for), serves `vite` and `vite
// preview` cross-origin isolated (WASM threads need it), builds workers as ES modules (the library's
// worker loads onnxruntime-web with a dynamic import), keeps onnxruntime-web's WebGPU build (and its
// 29 MB WASM) out of an app that does not ask for it, and keeps the dev server from pre-bundling the
// library, so `import.meta.url` still points into the package there.
import { existsSync, readdirSync, readFileSync, realpathSync } from 'node:fs';
import { dirname, join, sep } from 'node:path';
import { fileURLToPath } from 'node:url';
import { isModelSet, MODEL_FOLDERS, MODEL_SETS, type ModelSet } from '../loading/model-sets.js';

/** The model sets that ship in the package: the default one and the folders beside it. */
export type FlagModelSet = ModelSet;

/** `Cross-Origin-Embedder-Policy` values that make a page cross-origin isolated. */
export type EmbedderPolicy = 'require-corp' | 'credentialless';

export interface FlagAvatarPluginOptions {
  /**
   * Folder of the build output (relative to `build.outDir`) the models are written to. Default
   * `<build.assetsDir>/models`, which is where `FlagAvatar.create()` looks when no `modelBaseUrl` is
   * given and the library is bundled into a chunk in `build.assetsDir` (Vite's default layout).
   */
  dir?: string;
  /**
   * The model sets copied into the build, as `create({ model })` names them. Default `['default']`:
   * the others (`'temporal'`, `'commercial'`, `'commercial-temporal'`) are fetched only by apps that ask
   * for them, so a build carries them only when listed.
   */
  models?: readonly FlagModelSet[];
  /** Also copy `body.bin`, the full-resolution mesh (`body: 'full'`), about 2 MB. Default false. */
  fullBody?: boolean;
  /**
   * Also copy each set's `flow_normalize.onnx` (1.5 MB), which only `logLikelihood()` reads (fetched on
   * its first call). Default false: a `logLikelihood()` in a build without it fails with a
   * `FlagLoadError` that names this option.
   */
  likelihood?: boolean;
  /**
   * Serve `vite` and `vite preview` with `Cross-Origin-Opener-Policy: same-origin` and this
   * `Cross-Origin-Embedder-Policy`, so the page is cross-origin isolated and onnxruntime-web can use
   * threads. Default `'require-corp'`; `false` for apps that set the headers themselves (headers the
   * app's own `server.headers` / `preview.headers` set are kept either way). A production host needs
   * the same two headers: see docs/api.md.
   */
  crossOriginIsolation?: EmbedderPolicy | boolean;
  /**
   * Bundle onnxruntime-web's WebGPU build for `executionProviders: ['webgpu', ...]`. Default false:
   * the build then leaves out that runtime and its asyncify WASM (29 MB), and a `create()` that asks
   * for WebGPU fails with a `FlagError` that names this option.
   */
  webgpu?: boolean;
}

type Headers = Record<string, string | string[] | number | undefined>;

/** A plugin that only resolves and loads modules (the one this plugin adds to worker builds). */
export interface ResolvePlugin {
  readonly name: string;
  /** Before Vite's own resolver, which would otherwise find the real module first. */
  readonly enforce: 'pre';
  resolveId(id: string, importer?: string): string | null;
  load(id: string): string | null;
}

/** The parts of Vite's config this plugin reads and sets. */
export interface ViteConfigSubset {
  worker?: { format?: 'es' | 'iife'; plugins?: () => unknown[] };
  optimizeDeps?: { exclude?: string[] };
  server?: { headers?: Headers };
  preview?: { headers?: Headers };
}

/** The part of Rollup's plugin context this plugin uses. */
export interface EmitFileContext {
  emitFile(file: { type: 'asset'; fileName: string; source: Uint8Array }): string;
}

export interface FlagAvatarVitePlugin extends ResolvePlugin {
  readonly name: 'flag-avatar';
  config(config: ViteConfigSubset): ViteConfigSubset;
  configResolved(config: { build: { assetsDir: string } }): void;
  generateBundle(this: EmitFileContext): void;
}

/** The error `FlagAvatar.create()` reports when WebGPU was asked for in a build without it. */
export const WEBGPU_NOT_BUILT =
  "onnxruntime-web's WebGPU build is not in this app: enable it with flagAvatar({ webgpu: true }) in vite.config";

const NO_WEBGPU_ID = '\0flag-avatar:no-webgpu';
// The flow's inverse direction, read by logLikelihood() alone.
const LIKELIHOOD_FILE = 'flow_normalize.onnx';
// Every file of a model set the library may fetch; body meshes live in the default set's folder.
const isModelFile = (name: string): boolean => name.endsWith('.onnx') || name === 'manifest.json';

/** This file's folder, the package's dist/ (real path: installs from a tarball or a link alike). */
function distDir(): string {
  const here = dirname(fileURLToPath(import.meta.url));
  return existsSync(here) ? realpathSync(here) : here;
}

/**
 * Resolves the library's own `import('onnxruntime-web/webgpu')` to a module that throws, so the
 * bundler never sees the WebGPU runtime; the app's own imports of it are left alone.
 */
function webgpuStub(dist: string): ResolvePlugin {
  return {
    name: 'flag-avatar:no-webgpu',
    enforce: 'pre',
    resolveId(id, importer) {
      if (id !== 'onnxruntime-web/webgpu' || importer === undefined) return null;
      const from = existsSync(importer) ? realpathSync(importer) : importer;
      return from === dist || from.startsWith(`${dist}${sep}`) ? NO_WEBGPU_ID : null;
    },
    load(id) {
      return id === NO_WEBGPU_ID ? `throw new Error(${JSON.stringify(WEBGPU_NOT_BUILT)});\n` : null;
    },
  };
}

/** The `(from, to)` pairs of every file the named sets need, below `dir` in the build. */
export function modelFiles(root: string, dir: string, sets: readonly string[], fullBody: boolean, likelihood = false): [string, string][] {
  const out: [string, string][] = [];
  for (const set of new Set(sets)) {
    if (!isModelSet(set)) {
      throw new TypeError(`flagAvatar(): options.models: unknown model set '${set}' (one of ${MODEL_SETS.map((s) => `'${s}'`).join(', ')})`);
    }
    const sub = MODEL_FOLDERS[set].replace(/\/$/, '');
    const from = join(root, sub);
    if (!existsSync(join(from, 'manifest.json'))) throw new TypeError(`flagAvatar(): options.models: no model set '${set}' at ${from}`);
    const files = readdirSync(from).filter((n) => isModelFile(n) && (likelihood || n !== LIKELIHOOD_FILE));
    for (const name of files.sort()) out.push([join(from, name), sub ? `${dir}/${sub}/${name}` : `${dir}/${name}`]);
  }
  // Every set reads its body from the default set's folder (the other manifests' body_base is '../').
  for (const name of ['body-web.bin', ...(fullBody ? ['body.bin'] : [])]) out.push([join(root, name), `${dir}/${name}`]);
  return out;
}

/** The two headers, unless the app's own config already sets them. */
function isolationHeaders(policy: EmbedderPolicy, own: Headers | undefined): Headers {
  const has = (name: string): boolean => Object.keys(own ?? {}).some((k) => k.toLowerCase() === name.toLowerCase());
  return {
    ...(has('Cross-Origin-Opener-Policy') ? {} : { 'Cross-Origin-Opener-Policy': 'same-origin' }),
    ...(has('Cross-Origin-Embedder-Policy') ? {} : { 'Cross-Origin-Embedder-Policy': policy }),
    ...own,
  };
}

export function flagAvatar(options: FlagAvatarPluginOptions = {}): FlagAvatarVitePlugin {
  let dir = options.dir;
  const sets = options.models ?? ['default'];
  if (!Array.isArray(sets) || sets.length === 0) throw new TypeError("flagAvatar(): options.models: a non-empty list of model sets, e.g. ['default', 'temporal']");
  const isolation = options.crossOriginIsolation ?? 'require-corp';
  if (isolation !== true && isolation !== false && isolation !== 'require-corp' && isolation !== 'credentialless') {
    throw new TypeError(`flagAvatar(): options.crossOriginIsolation: 'require-corp', 'credentialless' or false, got ${JSON.stringify(isolation)}`);
  }
  const policy: EmbedderPolicy | null = isolation === false ? null : isolation === true ? 'require-corp' : isolation;
  const dist = distDir();
  const stub = options.webgpu === true ? null : webgpuStub(dist);
  return {
    name: 'flag-avatar',
    enforce: 'pre',
    config(config) {
      // Worker bundles get their own plugin list: the library's worker imports the runtime too.
      const own = config.worker?.plugins;
      return {
        worker: { format: config.worker?.format ?? 'es', ...(stub ? { plugins: () => [...(own?.() ?? []), stub] } : {}) },
        optimizeDeps: { exclude: ['flag-avatar', 'onnxruntime-web', 'onnxruntime-web/wasm', 'onnxruntime-web/webgpu'] },
        ...(policy
          ? { server: { headers: isolationHeaders(policy, config.server?.headers) }, preview: { headers: isolationHeaders(policy, config.preview?.headers) } }
          : {}),
      };
    },
    configResolved(config) {
      dir ??= `${config.build.assetsDir.replace(/\/+$/, '')}/models`;
    },
    resolveId(id, importer) {
      return stub ? stub.resolveId(id, importer) : null;
    },
    load(id) {
      return stub ? stub.load(id) : null;
    },
    generateBundle() {
      for (const [from, to] of modelFiles(join(dist, 'models'), dir as string, sets, options.fullBody === true, options.likelihood === true)) {
        this.emitFile({ type: 'asset', fileName: to, source: readFileSync(from) });
      }
    },
  };
}
