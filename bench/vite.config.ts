import { resolve } from 'node:path';
import { defineConfig } from 'vite';

const here = import.meta.dirname;
const repo = resolve(here, '..');
// Cross-origin isolation (SharedArrayBuffer) is what lets onnxruntime-web's WASM use threads; every
// bench page gets it, the single-thread runs just ask for one thread.
const isolationHeaders = {
  'Cross-Origin-Opener-Policy': 'same-origin',
  'Cross-Origin-Embedder-Policy': 'require-corp',
};

export default defineConfig({
  root: here,
  publicDir: resolve(repo, 'public'),
  logLevel: 'warn',
  server: { headers: isolationHeaders, host: '127.0.0.1' },
  preview: { headers: isolationHeaders, host: '127.0.0.1' },
  optimizeDeps: { exclude: ['onnxruntime-web', 'onnxruntime-web/wasm', 'onnxruntime-web/webgpu'] },
  worker: { format: 'es' },
  build: {
    outDir: resolve(repo, '.cache/bench/web'),
    emptyOutDir: true,
    target: 'es2022',
    // onnxruntime-web's WASM threads re-import the chunk holding it inside each worker; the modulepreload
    // polyfill (which touches `document`) must not land in that chunk or the threads never start.
    modulePreload: { polyfill: false },
    rollupOptions: {
      input: { index: resolve(here, 'index.html') },
      // The onnxruntime-web bundle is large; the per-plugin timing notice is noise here.
      checks: { bundlerTimings: false },
    },
  },
});
