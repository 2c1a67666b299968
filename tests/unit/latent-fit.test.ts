import { describe, expect, it } from 'vitest';
import { fitLatent, LATENT_FIT_DEFAULTS, observationResidual, RESIDUAL_ROWS } from '../../web/src/fit/index.js';
import { loadFixture } from './fixtures.js';

interface FitOutcome {
  z: number[][];
  steps: number[];
  energy_end: number[];
}

interface Fixture extends FitOutcome {
  config: { iterations: number; sigma_position: number; sigma_rotation: number; damping: number; step: number; jacobian_reuse: number; prior: 'origin' | 'region' };
  default_prior: string;
  parents: number[];
  rest: number[];
  decoder: { w1: number[]; b1: number[]; w2: number[]; b2: number[]; hidden: number };
  observation: number[][];
  hand_visible: number[][];
  z0: number[][];
  residual_at_z0: number[][];
  pose: number[][];
  energy_start: number[];
  damping: number[];
  jacobian_age: number[];
  plain: FitOutcome;
  next_frame: FitOutcome & { observation: number[][]; energy_start: number[]; jacobian_age: number[] };
  region: FitOutcome & { mu: number[][]; log_sigma: number[][]; energy_start: number[] };
}

const fx = loadFixture<Fixture>('latent-fit.json');
const H = fx.decoder.hidden;

/** The fixture's synthetic decoder: pose = 0.4 tanh(W1 z + b1) W2 + b2, float32 out like the ONNX flow. */
function decodeRow(z: ArrayLike<number>, zo: number, out: Float32Array, o: number): void {
  const { w1, b1, w2, b2 } = fx.decoder;
  const h = new Float64Array(H);
  for (let i = 0; i < H; i++) {
    let s = b1[i];
    for (let k = 0; k < 66; k++) s += w1[i * 66 + k] * z[zo + k];
    h[i] = 0.4 * Math.tanh(s);
  }
  for (let j = 0; j < 66; j++) {
    let s = b2[j];
    for (let i = 0; i < H; i++) s += w2[j * H + i] * h[i];
    out[o + j] = s;
  }
}

const decode = async (z: Float32Array): Promise<Float32Array> => {
  const out = new Float32Array(z.length);
  for (let r = 0; r < z.length / 66; r++) decodeRow(z, r * 66, out, r * 66);
  return out;
};

const frames = fx.observation.map((obs, i) => ({ observation: obs, handVisible: fx.hand_visible[i], rest: Float64Array.from(fx.rest) }));
const options = {
  iterations: fx.config.iterations,
  sigmaPosition: fx.config.sigma_position,
  sigmaRotation: fx.config.sigma_rotation,
  damping: fx.config.damping,
  step: fx.config.step,
  jacobianReuse: fx.config.jacobian_reuse,
  prior: fx.config.prior,
};

function expectOutcome(res: { z: Float32Array; steps: Uint8Array; energyEnd: Float64Array }, want: FitOutcome): void {
  expect(Array.from(res.steps)).toEqual(want.steps);
  for (let i = 0; i < want.z.length; i++) {
    expect(Math.abs(res.energyEnd[i] - want.energy_end[i]) / want.energy_end[i]).toBeLessThan(1e-4);
    for (let k = 0; k < 66; k++) expect(res.z[i * 66 + k]).toBeCloseTo(want.z[i][k], 3);
  }
}

describe('latent fit, parity with the Python reference (tests/fixtures/latent-fit.json)', () => {
  it('uses the same defaults as the reference fixture except the iteration count and prior it was written with', () => {
    expect({ ...LATENT_FIT_DEFAULTS, iterations: fx.config.iterations, prior: fx.config.prior }).toEqual(options);
    expect(LATENT_FIT_DEFAULTS.prior).toBe(fx.default_prior);
  });

  it("measures z against the LRA's region with prior 'region' as the reference does", async () => {
    const withRegion = frames.map((f, i) => ({ ...f, region: { mu: fx.region.mu[i], logSigma: fx.region.log_sigma[i] } }));
    const res = await fitLatent(decode, fx.parents, withRegion, Float32Array.from(fx.z0.flat()), { ...options, prior: 'region' });
    expectOutcome(res, fx.region);
    fx.region.energy_start.forEach((e, i) => expect(res.energyStart[i]).toBeCloseTo(e, 2));
    // A different end from the origin prior's: the prior really entered.
    expect(Array.from(res.z.subarray(0, 66))).not.toEqual(fx.z[0].map((v) => Math.fround(v)));
  });

  it("refuses prior 'region' without a frame's region", async () => {
    await expect(fitLatent(decode, fx.parents, frames, Float32Array.from(fx.z0.flat()), { ...options, prior: 'region' })).rejects.toMatchObject({ name: 'FlagInputError', field: 'frames[0].region' });
  });

  it('computes the same observation residual', () => {
    const r = new Float64Array(RESIDUAL_ROWS);
    const pose = new Float32Array(66);
    fx.z0.forEach((z0, i) => {
      decodeRow(z0, 0, pose, 0);
      observationResidual(fx.parents, frames[i].rest, pose, 0, frames[i].observation, 0, frames[i].handVisible, 0, { sigmaPosition: options.sigmaPosition, sigmaRotation: options.sigmaRotation }, r, 0);
      for (let k = 0; k < RESIDUAL_ROWS; k++) expect(r[k]).toBeCloseTo(fx.residual_at_z0[i][k], 3);
    });
  });

  it('takes the same steps to the same latents, poses and energies', async () => {
    const res = await fitLatent(decode, fx.parents, frames, Float32Array.from(fx.z0.flat()), options);
    expect(Array.from(res.steps)).toEqual(fx.steps);
    for (let i = 0; i < frames.length; i++) {
      expect(res.energyStart[i]).toBeCloseTo(fx.energy_start[i], 2);
      expect(Math.abs(res.energyEnd[i] - fx.energy_end[i]) / fx.energy_end[i]).toBeLessThan(1e-4);
      for (let k = 0; k < 66; k++) {
        expect(res.z[i * 66 + k]).toBeCloseTo(fx.z[i][k], 3);
        expect(res.pose[i * 66 + k]).toBeCloseTo(fx.pose[i][k], 4);
      }
    }
  });

  it('matches the plain method (finite differences every round) with jacobianReuse 0', async () => {
    const res = await fitLatent(decode, fx.parents, frames, Float32Array.from(fx.z0.flat()), { ...options, jacobianReuse: 0 });
    expectOutcome(res, fx.plain);
    expect(Array.from(res.jacobianAge)).toEqual(fx.jacobian_age);
  });

  it('continues a stream from the carried Jacobian as the reference does', async () => {
    const first = await fitLatent(decode, fx.parents, frames, Float32Array.from(fx.z0.flat()), options);
    expect(Array.from(first.jacobianAge)).toEqual(fx.jacobian_age);
    fx.damping.forEach((d, i) => expect(first.damping[i]).toBeCloseTo(d, 9));
    const next = fx.next_frame.observation.map((obs, i) => ({ ...frames[i], observation: obs }));
    const rows: number[] = [];
    const counting = (z: Float32Array, r: number) => {
      rows.push(r);
      return decode(z);
    };
    const res = await fitLatent(counting, fx.parents, next, first.z, options, first);
    expectOutcome(res, fx.next_frame);
    fx.next_frame.energy_start.forEach((e, i) => expect(res.energyStart[i]).toBeCloseTo(e, 2));
    expect(Array.from(res.jacobianAge)).toEqual(fx.next_frame.jacobian_age);
    // Every frame starts from its carried Jacobian: the first round decodes one row per frame.
    expect(rows[0]).toBe(1);
  });

  it('decodes one row per round on a carried Jacobian until a step is refused, then finite differences', async () => {
    const one = [frames[0]];
    const first = await fitLatent(decode, fx.parents, one, Float32Array.from(fx.z0[0]), { ...options, iterations: 6 });
    const rows: number[] = [];
    const counting = (z: Float32Array, r: number) => {
      rows.push(r);
      return decode(z);
    };
    const res = await fitLatent(counting, fx.parents, one, first.z, options, first);
    expect(rows.length).toBe(options.iterations + 1);
    expect(rows[0]).toBe(1);
    expect(rows[rows.length - 1]).toBe(1); // the last round only checks its candidate
    const fd = rows.indexOf(67);
    if (fd >= 0) expect(rows.slice(fd, -1).every((r) => r === 67)).toBe(true);
    expect(rows.every((r) => r === 1 || r === 67)).toBe(true);
    expect(res.steps[0]).toBeGreaterThan(0);
    expect(res.energyEnd[0]).toBeLessThan(res.energyStart[0]);
    expect(res.jacobianAge[0]).toBe(fd >= 0 ? 0 : 1);
    // Too old to reuse: finite differences from the first round.
    const before = rows.length;
    const stale = await fitLatent(counting, fx.parents, one, first.z, options, { ...first, jacobianAge: [options.jacobianReuse] });
    expect(stale.jacobianAge[0]).toBe(0);
    expect(rows[before]).toBe(67);
  });

  it('lowers the energy of every frame with a tracked hand and leaves the others alone', async () => {
    const res = await fitLatent(decode, fx.parents, frames, Float32Array.from(fx.z0.flat()), options);
    for (let i = 0; i < frames.length; i++) {
      const tracked = frames[i].handVisible.some((v) => v > 0.5);
      if (tracked) expect(res.energyEnd[i]).toBeLessThan(0.5 * res.energyStart[i]);
      else {
        expect(res.steps[i]).toBe(0);
        expect(Array.from(res.z.subarray(i * 66, (i + 1) * 66))).toEqual(Array.from(Float32Array.from(fx.z0[i])));
      }
    }
  });

  it('zero iterations decodes the start and changes nothing', async () => {
    const res = await fitLatent(decode, fx.parents, frames, Float32Array.from(fx.z0.flat()), { ...options, iterations: 0 });
    expect(Array.from(res.z)).toEqual(Array.from(Float32Array.from(fx.z0.flat())));
    expect(Array.from(res.energyEnd)).toEqual(Array.from(res.energyStart));
  });
});
