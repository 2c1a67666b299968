// `node bench/engine.mjs [rounds]`: the TypeScript ONNX engine against onnxruntime-web in one Node
// process (see bench/src/engine.ts). Node cannot load TypeScript here, so vite bundles it first.
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';
import { build } from 'vite';

const root = resolve(dirname(fileURLToPath(import.meta.url)), '..');
const outDir = join(root, '.cache', 'bench', 'engine');

await build({
  configFile: false,
  root,
  publicDir: false,
  logLevel: 'warn',
  build: {
    ssr: true,
    outDir,
    emptyOutDir: true,
    target: 'node20',
    minify: false,
    rollupOptions: { input: { engine: join(root, 'bench', 'src', 'engine.ts') }, output: { entryFileNames: '[name].mjs' } },
  },
});

const { main } = await import(pathToFileURL(join(outDir, 'engine.mjs')).href);
await main({ root, rounds: Number(process.argv[2] ?? 10) });
