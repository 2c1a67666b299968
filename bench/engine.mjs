// `node bench/engine.mjs [rounds]`: the TypeScript ONNX engine against onnxruntime-web in one Node
// process (see bench/src/engine.ts).
import { join } from 'node:path';
import { pathToFileURL } from 'node:url';
import { bundle, root } from './bundle.mjs';

const outDir = join(root, '.cache', 'bench', 'engine');
await bundle({ engine: join(root, 'bench', 'src', 'engine.ts') }, outDir);
const { main } = await import(pathToFileURL(join(outDir, 'engine.mjs')).href);
await main({ root, rounds: Number(process.argv[2] ?? 10) });
