// `npm run bench` (see docs/bench.md): the driver and the Node bench are bundled into .cache/bench/build
// first, then the driver runs every step.
import { join } from 'node:path';
import { pathToFileURL } from 'node:url';
import { ensureChromium } from '../scripts/chromium.mjs';
import { ensurePythonEnv } from '../scripts/python-env.mjs';
import { bundle, root } from './bundle.mjs';

const outDir = join(root, '.cache', 'bench', 'build');
await bundle(
  { driver: join(root, 'bench', 'driver.ts'), 'node-bench': join(root, 'bench', 'src', 'node.ts'), 'soak-node': join(root, 'bench', 'src', 'soak-node.ts') },
  outDir,
);

const python = process.env.FLAG_PYTHON ?? ensurePythonEnv();
const chromium = ensureChromium();
const { main } = await import(pathToFileURL(join(outDir, 'driver.mjs')).href);
try {
  process.exitCode = await main({ root, argv: process.argv.slice(2), python, chromium });
} catch (e) {
  console.error(`bench: ${e instanceof Error ? e.message : String(e)}`);
  process.exitCode = 1;
}
