// The worker path of a temporal model: the page sends temporal.onnx and the window spec with init and
// each request's window arrays as transfers; the worker entry opens the set and solves with them.
import { readFileSync } from 'node:fs';
import { resolve } from 'node:path';
import { afterEach, describe, expect, it, vi } from 'vitest';
import type { SolveBatch, SolveRequest } from '../../web/src/runtime/engine.js';
import { FRAME_STRIDE, packFrame, resolveInputOptions } from '../../web/src/input/tracking-input.js';
import { loadBody } from '../../web/src/avatar/flag-body.js';
import type { FromWorker, ToWorker } from '../../web/src/worker/protocol.js';
import { coldWindows } from '../../web/src/temporal/index.js';
import { type WorkerLike, WorkerRunner } from '../../web/src/worker/worker-client.js';
import { modelsDir, standing } from './avatar-helpers.js';

const SPEC = { window: 30, rate: 30, features: 32 };
const dir = resolve(modelsDir, 'temporal');
const read = (name: string) => new Uint8Array(readFileSync(resolve(dir, name)));
const modelBytes = () => ({ lra: read('lra.onnx'), generate: read('flow_generate.onnx'), normalize: read('flow_normalize.onnx'), temporal: read('temporal.onnx') });
const urls = { lra: 'lra.onnx', generate: 'flow_generate.onnx', normalize: 'flow_normalize.onnx', temporal: 'temporal.onnx' };
const skeleton = loadBody(new Uint8Array(readFileSync(resolve(modelsDir, 'body-web.bin'))), 'body-web.bin', 'web').skeleton;

function request(window = true): SolveRequest {
  const frames = new Float64Array(FRAME_STRIDE);
  packFrame(standing, resolveInputOptions(undefined), frames, 0);
  return { frames, betas: new Float64Array(10), latent: 'mean', samples: 0, seed: 1, window: window ? coldWindows(frames, 1, SPEC.window) : undefined };
}

describe('WorkerRunner (page side) with a temporal model', () => {
  it('sends the window spec and temporal.onnx with init, and transfers every request buffer', async () => {
    const sent: { message: ToWorker; transfer: Transferable[] }[] = [];
    let listener: ((ev: MessageEvent<FromWorker>) => void) | null = null;
    const worker: WorkerLike = {
      postMessage(message, transfer = []) {
        sent.push({ message, transfer });
        const reply: FromWorker = message.type === 'solve' ? { type: 'ok', id: message.id, batch: { n: 1 } as unknown as SolveBatch } : { type: 'ok', id: message.id, numThreads: 1 };
        setTimeout(() => listener?.({ data: reply } as MessageEvent<FromWorker>), 1);
      },
      addEventListener(type: string, l: unknown) {
        if (type === 'message') listener = l as (ev: MessageEvent<FromWorker>) => void;
      },
      terminate() {},
    };
    const runner = WorkerRunner.open(worker, 5000);
    const models = modelBytes();
    await runner.init(models, urls, {}, skeleton, undefined, SPEC);
    const init = sent[0];
    expect(init.message).toMatchObject({ type: 'init', temporal: SPEC });
    expect(init.transfer).toContain(models.temporal.buffer);
    const req = request();
    await runner.solve(req);
    const solve = sent[1];
    expect(solve.message.type).toBe('solve');
    for (const a of [req.frames, req.betas, req.window!.window, req.window!.visible, req.window!.valid]) expect(solve.transfer).toContain(a.buffer);
  });
});

interface Scope {
  name?: string;
  onmessage?: ((ev: { data: ToWorker }) => void) | null;
  postMessage?: (m: FromWorker, transfer?: Transferable[]) => void;
  close?: () => void;
}
const scope = globalThis as unknown as Scope;

describe('worker entry with a temporal model', () => {
  afterEach(() => {
    delete scope.name;
    delete scope.onmessage;
    delete scope.postMessage;
    delete scope.close;
  });

  /** The worker entry loaded on this scope; `reply` sends a message and waits for its answer. */
  async function workerEntry(): Promise<(msg: ToWorker) => Promise<FromWorker>> {
    const posted: { m: FromWorker; transfer?: Transferable[] }[] = [];
    scope.postMessage = (m, transfer) => posted.push({ m, transfer });
    scope.close = () => undefined;
    scope.name = 'flag-avatar';
    vi.resetModules();
    await import('../../web/src/worker/worker.js');
    // A slow solve posts 'busy' heartbeats between answers, so count answers only.
    const answers = () => posted.filter((p) => p.m.type !== 'busy');
    return async (msg) => {
      const before = answers().length;
      scope.onmessage!({ data: msg });
      await vi.waitFor(() => expect(answers().length).toBeGreaterThan(before), { timeout: 20_000 });
      return answers().at(-1)!.m;
    };
  }

  it('opens the set and solves with the window it is sent; without one the request fails', async () => {
    const reply = await workerEntry();
    expect(await reply({ type: 'init', id: 1, models: modelBytes(), urls, runtime: { numThreads: 1 }, skeleton, temporal: SPEC })).toMatchObject({ type: 'ok', id: 1 });
    const ok = await reply({ type: 'solve', id: 2, request: request() });
    expect(ok.type).toBe('ok');
    const batch = (ok as FromWorker & { type: 'ok' }).batch!;
    expect(Array.from(batch.joints).every(Number.isFinite)).toBe(true);
    expect(batch.joints[46]).toBeCloseTo(1.62, 4);
    const missing = await reply({ type: 'solve', id: 3, request: request(false) });
    expect(missing).toMatchObject({ type: 'error', id: 3, error: { message: expect.stringMatching(/needs the window/) } });
    await reply({ type: 'dispose', id: 4 });
  });

  it('opens without flow_normalize.onnx; the first likelihood request brings it, later ones need not', async () => {
    const reply = await workerEntry();
    const { normalize, ...without } = modelBytes();
    expect(await reply({ type: 'init', id: 1, models: without, urls, runtime: { numThreads: 1 }, skeleton, temporal: SPEC })).toMatchObject({ type: 'ok', id: 1 });
    const solved = (await reply({ type: 'solve', id: 2, request: request() })) as FromWorker & { type: 'ok' };
    const likelihood = (id: number, bytes?: Uint8Array) => {
      const r = request();
      return reply({ type: 'logLikelihood', id, request: { frames: r.frames, betas: r.betas, poses: solved.batch!.pose, window: r.window, normalize: bytes } });
    };
    expect(await likelihood(3)).toMatchObject({ type: 'error', id: 3, error: { message: expect.stringMatching(/flow_normalize\.onnx was not given/) } });
    const first = (await likelihood(4, normalize)) as FromWorker & { type: 'ok' };
    const again = (await likelihood(5)) as FromWorker & { type: 'ok' };
    expect(Number.isFinite(first.logLikelihood![0])).toBe(true);
    expect(again.logLikelihood![0]).toBeCloseTo(first.logLikelihood![0], 3);
    await reply({ type: 'dispose', id: 6 });
  });
});
