// The TypeScript ONNX engine (web/src/onnx) against onnxruntime-web on every shipped graph,
// on random and on recorded inputs, and the errors it gives for files and feeds it cannot run.
import { readdirSync, readFileSync, statSync } from 'node:fs';
import { basename, dirname, join, relative } from 'node:path';
import type * as Ort from 'onnxruntime-web';
import { afterAll, beforeAll, describe, expect, it } from 'vitest';
import { FlagInputError, FlagModelError } from '../../web/src/errors/index.js';
import { JsSession, type SessionTensor } from '../../web/src/onnx/index.js';
import { loadRuntime } from '../../web/src/runtime/flag-models.js';
import { modelsDir, thrown } from './avatar-helpers.js';
import { loadFixture } from './fixtures.js';
import { bytesField, intField, str } from './protobuf-writer.js';
import { rng } from './rigs.js';

function onnxFiles(dir: string): string[] {
  return readdirSync(dir).flatMap((f) => {
    const p = join(dir, f);
    return statSync(p).isDirectory() ? onnxFiles(p) : f.endsWith('.onnx') ? [p] : [];
  });
}
const FILES = onnxFiles(modelsDir).map((p) => relative(modelsDir, p)).sort();


interface FixtureTensor {
  shape: number[];
  data: number[];
}
interface ParityFixture {
  tolerance: number;
  cases: { name: string; batch: number; inputs: Record<string, FixtureTensor>; outputs: Record<string, Record<string, FixtureTensor>> }[];
}

/** Every row of each input over a fixture's cases, for sampling realistic conditions. */
function fixtureRows(fx: ParityFixture): Map<string, number[][]> {
  const rows = new Map<string, number[][]>();
  for (const c of fx.cases) {
    for (const [name, t] of Object.entries(c.inputs)) {
      const per = t.data.length / t.shape[0];
      const list = rows.get(name) ?? [];
      for (let b = 0; b < t.shape[0]; b++) list.push(t.data.slice(b * per, (b + 1) * per));
      rows.set(name, list);
    }
  }
  return rows;
}

const ROWS = { '': fixtureRows(loadFixture<ParityFixture>('onnx-parity.json')), 'temporal/': fixtureRows(loadFixture<ParityFixture>('onnx-parity-temporal.json')) };

/**
 * Seeded feeds at batch `batch`. Conditions (observation, window, ...) are the fixture's recorded frames
 * drawn at random, non-mask values jittered by N(0, 0.02); z and the contact features ~N(0, 1) and
 * N(0, 0.5): the flows are only accurate near the poses and conditions they were trained on (random
 * observations give |z| in the hundreds, where float32 rounding alone differs by more than 1e-4).
 */
function randomFeeds(session: JsSession, file: string, batch: number, seed: number): Record<string, SessionTensor> {
  const u = rng(seed);
  const gauss = (): number => Math.sqrt(-2 * Math.log(1 - u())) * Math.cos(2 * Math.PI * u());
  const rows = file.startsWith('temporal/') ? ROWS['temporal/'] : ROWS[''];
  // One recorded frame per batch row, the same for every input (a hidden hand's slots hold junk).
  const frames = Array.from({ length: batch }, () => Math.floor(u() * (rows.get('observation')?.length ?? 1)));
  const feeds: Record<string, SessionTensor> = {};
  for (const m of session.inputMetadata) {
    const dims = (m.shape ?? []).map((d) => d ?? batch);
    const n = dims.reduce((a, b) => a * b, 1);
    const recorded = m.name === 'pose' || m.name === 'z' ? undefined : rows.get(m.name);
    const mask = /visible|valid/.test(m.name);
    const data = new Float32Array(n);
    if (recorded) {
      const per = n / batch;
      for (let b = 0; b < batch; b++) {
        const row = recorded[frames[b]];
        for (let i = 0; i < per; i++) data[b * per + i] = mask ? row[i] : row[i] + 0.02 * gauss();
      }
    } else for (let i = 0; i < n; i++) data[i] = (m.name === 'z' ? 1 : 0.5) * gauss();
    feeds[m.name] = { dims, data };
  }
  return feeds;
}

/** max |a - b| / max(1, |b|). */
function relError(a: Float32Array, b: ArrayLike<number>): number {
  expect(a.length).toBe(b.length);
  let worst = 0;
  for (let i = 0; i < a.length; i++) worst = Math.max(worst, Math.abs(a[i] - b[i]) / Math.max(1, Math.abs(b[i])));
  return worst;
}

let ort: typeof Ort;
beforeAll(async () => {
  ort = await loadRuntime(['wasm']);
  ort.env.wasm.numThreads = 1;
});

describe.each(FILES)('the JS engine runs %s as onnxruntime-web does', (file) => {
  const bytes = new Uint8Array(readFileSync(join(modelsDir, file)));
  let js: JsSession;
  let reference: Ort.InferenceSession;
  // flow_normalize reads poses of the flow: its sibling flow_generate makes them from random z.
  let generate: JsSession | null = null;
  const feedsFor = (batch: number, seed: number): Record<string, SessionTensor> => {
    const feeds = randomFeeds(js, file, batch, seed);
    if (!generate) return feeds;
    const { pose: _, ...condition } = feeds;
    return { ...feeds, pose: generate.run({ ...condition, z: randomFeeds(generate, file, batch, seed + 1).z }).pose };
  };
  beforeAll(async () => {
    js = await JsSession.create(bytes, file);
    if (basename(file) === 'flow_normalize.onnx') {
      const sibling = join(dirname(file), 'flow_generate.onnx');
      generate = await JsSession.create(new Uint8Array(readFileSync(join(modelsDir, sibling))), sibling);
    }
    reference = await ort.InferenceSession.create(bytes, { executionProviders: ['wasm'] });
  });
  afterAll(async () => {
    await reference?.release();
  });

  it('has the same signature', () => {
    expect(js.inputNames).toEqual(reference.inputNames);
    expect(js.outputNames).toEqual(reference.outputNames);
    const shapes = (meta: readonly Ort.InferenceSession.ValueMetadata[]) => meta.map((m) => (m.isTensor ? m.shape.map((d) => (typeof d === 'number' ? d : null)) : null));
    expect(js.inputMetadata.map((m) => m.shape)).toEqual(shapes(reference.inputMetadata));
    expect(js.outputMetadata.map((m) => m.shape)).toEqual(shapes(reference.outputMetadata));
  });

  it.each([1, 7])('batch %i, random inputs', async (batch) => {
    for (const seed of [batch, 100 + batch]) {
      const feeds = feedsFor(batch, seed);
      const got = js.run(feeds);
      const want = await reference.run(Object.fromEntries(Object.entries(feeds).map(([k, v]) => [k, new ort.Tensor('float32', v.data, [...v.dims])])));
      for (const name of js.outputNames) {
        expect(got[name].dims).toEqual(want[name].dims);
        expect(relError(got[name].data, want[name].data as Float32Array), `${name}, seed ${seed}`).toBeLessThanOrEqual(1e-4);
      }
    }
  });
});

// Each fixture's graphs by the key its outputs use, and the inputs each reads.
const GRAPHS: Record<string, string> = { lra: 'lra.onnx', flow_generate: 'flow_generate.onnx', flow_normalize: 'flow_normalize.onnx', temporal: 'temporal.onnx' };

describe.each([
  { set: '', fixture: 'onnx-parity.json' },
  { set: 'temporal/', fixture: 'onnx-parity-temporal.json' },
])('the JS engine reproduces tests/fixtures/$fixture', ({ set, fixture }) => {
  const fx = loadFixture<ParityFixture>(fixture);
  it.each(fx.cases.map((c) => [c.name, c] as const))('%s', async (_name, c) => {
    for (const [key, outputs] of Object.entries(c.outputs)) {
      const file = `${set}${GRAPHS[key]}`;
      const js = await JsSession.create(new Uint8Array(readFileSync(join(modelsDir, file))), file);
      const feeds = Object.fromEntries(js.inputNames.map((n) => {
        // The flows read `pose` or `z` as their first input; the other graphs read the condition.
        const t = c.inputs[n];
        if (!t) throw new Error(`${fixture} ${c.name}: no input ${n} for ${file}`);
        return [n, { data: Float32Array.from(t.data), dims: t.shape }];
      }));
      const got = js.run(feeds);
      for (const [name, want] of Object.entries(outputs)) {
        expect(got[name].dims).toEqual(want.shape);
        expect(relError(got[name].data, want.data), `${file} ${name}`).toBeLessThanOrEqual(fx.tolerance);
      }
    }
  });
});

/** A float32 value info with fixed dims (a dim < 0 is the symbolic 'B'). */
const valueInfo = (name: string, dims: number[]): number[] => [
  ...str(1, name),
  ...bytesField(2, bytesField(1, [...intField(1, 1), ...bytesField(2, dims.flatMap((d) => bytesField(1, d < 0 ? str(2, 'B') : intField(1, d))))])),
];
const node = (op: string, ins: string[], outs: string[], name = ''): number[] => [...ins.flatMap((i) => str(1, i)), ...outs.flatMap((o) => str(2, o)), ...(name ? str(3, name) : []), ...str(4, op)];
const model = (nodes: number[][], inputs: number[][], outputs: number[][]): Uint8Array =>
  new Uint8Array([
    ...intField(1, 8),
    ...bytesField(7, [...nodes.flatMap((n) => bytesField(1, n)), ...inputs.flatMap((v) => bytesField(11, v)), ...outputs.flatMap((v) => bytesField(12, v))]),
    ...bytesField(8, intField(2, 17)),
  ]);

describe('JsSession errors', () => {
  const contacts = new Uint8Array(readFileSync(join(modelsDir, 'contacts.onnx')));

  it('runs a hand-built graph (the writer below is right)', () => {
    const s = JsSession.fromBytes(model([node('Tanh', ['x'], ['y'])], [valueInfo('x', [-1, 2])], [valueInfo('y', [-1, 2])]), 'tanh.onnx');
    expect(s.inputMetadata).toEqual([{ name: 'x', shape: [null, 2] }]);
    const y = s.run({ x: { data: Float32Array.of(0, 1, -2, 0.5), dims: [2, 2] } }).y;
    expect(y.dims).toEqual([2, 2]);
    [0, 1, -2, 0.5].forEach((x, i) => expect(y.data[i]).toBeCloseTo(Math.tanh(x), 6));
  });

  it('refuses a truncated file with a FlagModelError naming it', async () => {
    const e = await JsSession.create(contacts.subarray(0, contacts.length - 7), 'cut.onnx').catch((x: unknown) => x);
    expect(e).toBeInstanceOf(FlagModelError);
    expect((e as FlagModelError).model).toBe('cut.onnx');
    expect(thrown(() => JsSession.fromBytes(new Uint8Array(0), 'empty.onnx'), FlagModelError).message).toBe('empty.onnx: empty file');
  });

  it('refuses an unsupported operator at load, naming the file, the node and the operator', () => {
    const bytes = model([node('Tanh', ['x'], ['h'], 'first'), node('Softplus', ['h'], ['y'], 'second')], [valueInfo('x', [-1, 2])], [valueInfo('y', [-1, 2])]);
    const e = thrown(() => JsSession.fromBytes(bytes, 'soft.onnx'), FlagModelError);
    expect(e.model).toBe('soft.onnx');
    expect(e.message).toBe("soft.onnx: node 'second' (Softplus): unsupported operator 'Softplus'");
    // The shipped contact net with a Relu node's op_type (field 4, 4 bytes) renamed.
    const edited = contacts.slice();
    const at = Buffer.from(edited).indexOf(Buffer.from([0x22, 0x04, ...new TextEncoder().encode('Relu')]));
    expect(at).toBeGreaterThan(0);
    edited.set(new TextEncoder().encode('Relx'), at + 2);
    expect(thrown(() => JsSession.fromBytes(edited, 'contacts.onnx'), FlagModelError).message).toMatch(/^contacts\.onnx: node '.+' \(Relx\): unsupported operator 'Relx'$/);
  });

  it('refuses a missing feed, a wrong length and wrong dims with a FlagInputError naming the input', () => {
    const s = JsSession.fromBytes(contacts, 'contacts.onnx');
    const missing = thrown(() => s.run({}), FlagInputError);
    expect(missing.field).toBe('feeds.features');
    expect(missing.message).toBe('feeds.features: missing: contacts.onnx reads features [B, 48]');
    const short = thrown(() => s.run({ features: { data: new Float32Array(47), dims: [1, 48] } }), FlagInputError);
    expect(short.message).toBe('feeds.features: 47 values for dims [1, 48] (48 expected)');
    const dims = thrown(() => s.run({ features: { data: new Float32Array(48), dims: [48] } }), FlagInputError);
    expect(dims.message).toBe('feeds.features: dims [48], contacts.onnx reads [B, 48]');
    const extra = thrown(() => s.run({ features: { data: new Float32Array(48), dims: [1, 48] }, other: { data: new Float32Array(1), dims: [1] } }), FlagInputError);
    expect(extra.field).toBe('feeds.other');
  });
});
