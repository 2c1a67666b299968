// Node cannot load TypeScript here: the bench's entry points are bundled by vite (SSR, Node 20) first.
import { resolve, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { build } from 'vite';

export const root = resolve(dirname(fileURLToPath(import.meta.url)), '..');

/** Bundles `inputs` (name -> entry file) into `outDir` as `<name>.mjs`. */
export async function bundle(inputs, outDir) {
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
      rollupOptions: { input: inputs, output: { entryFileNames: '[name].mjs' } },
    },
  });
}
