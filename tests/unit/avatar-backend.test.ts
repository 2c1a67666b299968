// backend: 'js' through FlagAvatar: the same poses and likelihoods as onnxruntime-web for every shipped
// set; 'auto' hands over from the one to the other; the option checked like the others.
import { afterAll, describe, expect, it } from 'vitest';
import { FlagAvatar, type TrackingInput } from '../../web/src/index.js';
import { FlagInputError } from '../../web/src/errors/index.js';
import { createRejection, loadShippedModels, modelBaseUrl, ok } from './avatar-helpers.js';
import { backendOf, type Condition } from '../../web/src/runtime/flag-models.js';

/** Frame i of a person walking forward while turning, hands swinging (WebXR frame, 30 Hz). */
function frame(i: number): TrackingInput {
  const t = i / 30;
  const yaw = 0.6 * t;
  const q = [0, Math.sin(yaw / 2), 0, Math.cos(yaw / 2)];
  const head = [0.1 + 0.4 * t, 1.62 + 0.02 * Math.sin(6 * t), -0.2 - 0.5 * t];
  const hand = (side: number) => {
    const lx = 0.25 * side, ly = -0.5 + 0.1 * Math.sin(4 * t + side), lz = -0.3;
    const c = Math.cos(yaw), s = Math.sin(yaw);
    return { position: [head[0] + c * lx + s * lz, head[1] + ly, head[2] - s * lx + c * lz], quaternion: q };
  };
  return { head: { position: head, quaternion: q }, leftHand: hand(-1), rightHand: i % 4 === 3 ? null : hand(1) };
}

function maxDiff(a: ArrayLike<number>, b: ArrayLike<number>): number {
  expect(a.length).toBe(b.length);
  let m = 0;
  for (let i = 0; i < a.length; i++) m = Math.max(m, Math.abs(a[i] - b[i]));
  return m;
}

describe.each(['default', 'temporal', 'commercial'] as const)("backend: 'js' solves the %s set as onnxruntime-web does", (model) => {
  const avatars: FlagAvatar[] = [];
  afterAll(async () => {
    await Promise.all(avatars.map((a) => a.dispose()));
  });

  it('pose, joints and latent within 1e-4 over a stream of frames, and the same log-likelihood', async () => {
    const open = async (backend: 'js' | 'onnxruntime'): Promise<FlagAvatar> => {
      const a = await FlagAvatar.create({ modelBaseUrl, model, backend, warmup: 0, numThreads: 1 });
      avatars.push(a);
      return a;
    };
    const ort = await open('onnxruntime');
    const js = await open('js');
    expect(js.numThreads).toBe(1);
    let worst = 0;
    for (let i = 0; i < 8; i++) {
      const options = { time: 5000 + (i * 1000) / 30, fit: i % 2 === 0 ? ('latent+ik' as const) : undefined };
      const a = ok(await ort.solve(frame(i), options));
      const b = ok(await js.solve(frame(i), options));
      worst = Math.max(worst, maxDiff(a.pose, b.pose), maxDiff(a.joints, b.joints), maxDiff(a.latent!.mu, b.latent!.mu));
    }
    expect(worst).toBeLessThanOrEqual(1e-4);
    const last = ok(await ort.solve(frame(8), { time: 5000 + 8000 / 30 }));
    const [la, lb] = [await ort.logLikelihood(last.pose, frame(8)), await js.logLikelihood(last.pose, frame(8))];
    expect(Math.abs(la - lb) / Math.max(1, Math.abs(la))).toBeLessThanOrEqual(1e-4);
  });
});

describe("options.backend", () => {
  it('is refused with a FlagInputError naming it unless js or onnxruntime', async () => {
    const e = await createRejection({ modelBaseUrl, backend: 'wasm' as 'js' }, FlagInputError);
    expect(e.field).toBe('options.backend');
    expect(e.message).toBe(`options.backend: expected 'auto', 'js' or 'onnxruntime', got the string "wasm"`);
  });
});

describe("backend: 'auto'", () => {
  // Bit-exact comparisons tell the engines apart: they agree to float32 rounding, not to the bit.
  const condition: Condition = {
    batch: 2,
    // Two frames of head, left and right wrist: identity rotations (6D) and canonical positions.
    observation: Float32Array.from([[0, 1.55, 0], [-0.2, 1.1, 0.25], [0.2, 1.1, 0.25], [0, 1.5, 0.05], [-0.3, 1.2, 0.2], [0.25, 0.9, 0.1]].flatMap((p) => [1, 0, 0, 0, 1, 0, ...p])),
    betas: new Float32Array(20),
    handVisible: new Float32Array([1, 1, 1, 0]),
  };

  it('runs the first solves in the TypeScript engine, then every model in onnxruntime-web', async () => {
    const z = new Float32Array(2 * 66).map((_, i) => 0.3 * Math.sin(i));
    const auto = await loadShippedModels('', { numThreads: 1, backend: 'auto' });
    const before = await auto.decode(z, condition);
    const [js, ort] = await Promise.all([loadShippedModels('', { backend: 'js' }), loadShippedModels('', { backend: 'onnxruntime', numThreads: 1 })]);
    try {
      expect(Array.from(before)).toEqual(Array.from(await js.decode(z, condition)));
      await auto.handover();
      const after = await auto.decode(z, condition);
      expect(Array.from(after)).toEqual(Array.from(await ort.decode(z, condition)));
      expect(Array.from(after)).not.toEqual(Array.from(before));
      expect(maxDiff(after, before)).toBeLessThanOrEqual(1e-4);
      const lra = await auto.latentRegion(condition);
      expect(Array.from(lra.mu)).toEqual(Array.from((await ort.latentRegion(condition)).mu));
      // flow_normalize.onnx opens on first use: in the engine first, onnxruntime-web after.
      const pose = after;
      const z1 = (await auto.encode(pose, condition)).z;
      expect(Array.from(z1)).toEqual(Array.from((await js.encode(pose, condition)).z));
      await auto.handover();
      expect(Array.from((await auto.encode(pose, condition)).z)).toEqual(Array.from((await ort.encode(pose, condition)).z));
      expect(auto.numThreads).toBe(1);
      expect(backendOf({})).toBe('onnxruntime'); // in Node; 'auto' is the browsers' default
      expect(backendOf({ executionProviders: ['wasm'] })).toBe('onnxruntime');
    } finally {
      await Promise.all([js.release(), ort.release(), auto.release()]);
    }
  });
});
