// Session create and run times of the TypeScript engine ('js') and onnxruntime-web ('ort', wasm, one
// thread) for each graph of the default and temporal sets, at batch 1 and 16: rounds alternate which
// engine goes first, and the medians over rounds are printed with the js/ort ratio.
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { performance } from 'node:perf_hooks';
import { loadRuntime } from '../../web/src/runtime/flag-models.js';
import { JsSession, type SessionTensor } from '../../web/src/onnx/index.js';

const MODELS = ['lra.onnx', 'flow_generate.onnx', 'flow_normalize.onnx', 'contacts.onnx', 'temporal/temporal.onnx', 'temporal/lra.onnx'];
const BATCHES = [1, 16];
const RUNS = 20;

const median = (xs: number[]): number => {
  const s = [...xs].sort((a, b) => a - b);
  return s.length % 2 ? s[(s.length - 1) / 2] : (s[s.length / 2 - 1] + s[s.length / 2]) / 2;
};

function feeds(session: JsSession, batch: number): Record<string, SessionTensor> {
  let seed = 1;
  const u = (): number => ((seed = (seed * 16807) % 2147483647) / 2147483647);
  return Object.fromEntries(
    session.inputMetadata.map((m) => {
      const dims = (m.shape ?? []).map((d) => d ?? batch);
      const n = dims.reduce((a, b) => a * b, 1);
      const mask = /visible|valid/.test(m.name);
      return [m.name, { dims, data: Float32Array.from({ length: n }, () => (mask ? 1 : u() - 0.5)) }];
    }),
  );
}

export async function main({ root, rounds }: { root: string; rounds: number }): Promise<void> {
  const t0 = performance.now();
  const ort = await loadRuntime(['wasm']);
  ort.env.wasm.numThreads = 1;
  const bytes = new Map(MODELS.map((m) => [m, new Uint8Array(readFileSync(join(root, 'public', 'models', m)))]));
  // The first session of each engine: onnxruntime-web's includes importing and starting its WASM.
  const firstOrt = await ort.InferenceSession.create(bytes.get('contacts.onnx') as Uint8Array);
  const tOrt = performance.now() - t0;
  const t1 = performance.now();
  JsSession.fromBytes(bytes.get('contacts.onnx') as Uint8Array, 'contacts.onnx');
  const tJs = performance.now() - t1;
  await firstOrt.release();
  console.log(`first session (contacts.onnx, cold): ort ${tOrt.toFixed(1)} ms (import + WASM start), js ${tJs.toFixed(2)} ms`);

  const times = new Map<string, number[]>();
  const add = (key: string, ms: number): void => {
    const list = times.get(key) ?? [];
    list.push(ms);
    times.set(key, list);
  };
  for (let r = 0; r < rounds; r++) {
    for (const model of MODELS) {
      const data = bytes.get(model) as Uint8Array;
      const order = r % 2 === 0 ? (['js', 'ort'] as const) : (['ort', 'js'] as const);
      for (const engine of order) {
        let start = performance.now();
        const js = JsSession.fromBytes(data, model);
        const ortSession = engine === 'ort' ? await ort.InferenceSession.create(data, { executionProviders: ['wasm'], graphOptimizationLevel: 'all' }) : null;
        if (engine === 'js') add(`${model} create js`, performance.now() - start);
        else {
          // The JsSession above only makes the feeds: time onnxruntime's create alone.
          start = performance.now();
          const again = await ort.InferenceSession.create(data, { executionProviders: ['wasm'], graphOptimizationLevel: 'all' });
          add(`${model} create ort`, performance.now() - start);
          await again.release();
        }
        for (const batch of BATCHES) {
          const f = feeds(js, batch);
          const ortFeeds = ortSession ? Object.fromEntries(Object.entries(f).map(([k, v]) => [k, new ort.Tensor('float32', v.data, [...v.dims])])) : null;
          const once = async (): Promise<void> => {
            if (ortSession && ortFeeds) await ortSession.run(ortFeeds);
            else js.run(f);
          };
          await once();
          await once();
          start = performance.now();
          for (let i = 0; i < RUNS; i++) await once();
          add(`${model} run${batch} ${engine}`, (performance.now() - start) / RUNS);
        }
        await ortSession?.release();
      }
    }
  }
  const row = (label: string, key: string): string => {
    const js = median(times.get(`${key} js`) ?? []);
    const o = median(times.get(`${key} ort`) ?? []);
    return `  ${label.padEnd(10)} js ${js.toFixed(3).padStart(8)} ms   ort ${o.toFixed(3).padStart(8)} ms   js/ort ${(js / o).toFixed(2)}`;
  };
  console.log(`medians over ${rounds} rounds (runs: mean of ${RUNS} after 2 warm-up runs)`);
  for (const model of MODELS) {
    console.log(model);
    console.log(row('create', `${model} create`));
    for (const batch of BATCHES) console.log(row(`run b=${batch}`, `${model} run${batch}`));
  }
}
