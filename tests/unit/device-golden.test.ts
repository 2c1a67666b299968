// The device conventions against export/flag_avatar/device (tests/fixtures/device.json): the default viewer
// offset against the shipped body's eyes, the grip offsets, the height calibration and the arm span calibration.
import { readFileSync } from 'node:fs';
import { resolve } from 'node:path';
import { describe, expect, it } from 'vitest';
import {
  ArmSpanCalibration,
  ARM_SPAN_SIGMA,
  armSpan,
  BodyModel,
  betasForHeight,
  betasForHeightAndArmSpan,
  bodyHeight,
  FlagInputError,
  GRIP_GEOMETRY,
  gripOffset,
  HeightCalibration,
  heightForHead,
  heightForViewer,
  HEIGHT_SIGMA,
  HEIGHT_SIGMAS,
  STANDING_EYE_RISE,
  STANDING_EYE_RISES,
  heightRange,
  quaternionToMatrix,
  VIEWER_REFERENCE_HEIGHT,
  VIEWER_TO_HEAD,
  viewerOffset,
} from '../../web/src/index.js';

const root = resolve(import.meta.dirname, '../..');
interface Fixture {
  viewer_to_head: number[];
  reference_height: number;
  standing_eye_rises: { default: number; commercial: number };
  bodies: { betas: number[]; height: number; viewer_to_head: number[] }[];
  grips: Record<string, Record<'left' | 'right', { rotation: number[]; position: number[] }>>;
  height_sigma: number;
  height_sigmas: { default: number; commercial: number };
  arm_span_sigma: number;
  rest_arm_spans: number[];
  arm_spans: { height: number; arm_span: number; height_sigma: number; arm_span_sigma: number; betas: number[]; body_height: number; body_arm_span: number }[];
  calibration: { viewer_y: number; shape: number[] | null; standing_eye_rise: number | null; height: number; betas: number[] }[];
}
const fixture = JSON.parse(readFileSync(resolve(root, 'tests/fixtures/device.json'), 'utf8')) as Fixture;
const body = BodyModel.fromArrayBuffer(readFileSync(resolve(root, 'public/models/body.bin')), 'body.bin');

describe('device conventions (golden vectors)', () => {
  it('has the default viewer offset of the Python generator', () => {
    expect([...VIEWER_TO_HEAD]).toEqual(fixture.viewer_to_head);
    expect(VIEWER_REFERENCE_HEIGHT).toBe(fixture.reference_height);
    expect(STANDING_EYE_RISES).toEqual(fixture.standing_eye_rises);
    expect(STANDING_EYE_RISE).toBe(STANDING_EYE_RISES.default);
  });

  it('puts the head joint within 5 mm of where the generator eyes put it, scaled with the height', () => {
    for (const b of fixture.bodies) {
      const p = viewerOffset(b.height).position as number[];
      for (let i = 0; i < 3; i++) expect(Math.abs(p[i] - b.viewer_to_head[i])).toBeLessThan(0.005);
    }
    // Unscaled, the shortest and tallest bodies would be off by more.
    const short = fixture.bodies[0];
    expect(Math.abs((viewerOffset().position as number[])[2] - short.viewer_to_head[2])).toBeGreaterThan(0.01);
  });

  it('mirrors the grip table the generator inverts', () => {
    for (const [name, hands] of Object.entries(fixture.grips)) {
      for (const hand of ['left', 'right'] as const) {
        const o = gripOffset(GRIP_GEOMETRY[name], hand);
        const m = new Float64Array(9);
        quaternionToMatrix(o.quaternion as number[], 0, m, 0);
        for (let i = 0; i < 9; i++) expect(m[i]).toBeCloseTo(hands[hand].rotation[i], 9);
        for (let i = 0; i < 3; i++) expect((o.position as number[])[i]).toBeCloseTo(hands[hand].position[i], 12);
      }
    }
  });

  it('calibrates heights and betas as the Python reference does', () => {
    for (const c of fixture.calibration) {
      const h = heightForViewer(body, c.viewer_y, c.shape ?? undefined, c.standing_eye_rise ?? undefined);
      expect(h).toBeCloseTo(c.height, 6);
      const betas = betasForHeight(body, h, c.shape ?? undefined);
      for (let i = 0; i < 10; i++) expect(betas[i]).toBeCloseTo(c.betas[i], 5);
    }
  });
});

describe('HeightCalibration', () => {
  it('takes the median viewer height over its seconds, then holds the estimate', () => {
    const cal = new HeightCalibration(body, { seconds: 2 });
    let est = null;
    for (let i = 0; i <= 60 && !est; i++) est = cal.add(i === 10 ? 1.2 : 1.62, i * (2000 / 60)); // one glance down
    expect(est).not.toBeNull();
    expect(cal.ready).toBe(true);
    expect(est?.viewerHeight).toBe(1.62);
    expect(est?.height).toBeCloseTo(heightForViewer(body, 1.62), 9);
    expect(est?.clamped).toBe(false);
    expect(cal.add(1.0, 5000)).toBe(est);
    cal.reset();
    expect(cal.ready).toBe(false);
    expect(cal.estimate()).toBeNull();
  });

  it('clamps to the heights the betas reach and says so', () => {
    const cal = new HeightCalibration(body, { seconds: 0 });
    const est = cal.add(0.5, 0);
    expect(est?.clamped).toBe(true);
    expect(est?.height).toBe(heightRange(body)[0]);
  });

  it('finds the head joint height the demo gizmo gives', () => {
    const betas = betasForHeight(body, 1.8);
    const headY = body.restJoints(betas, body.createState())[15 * 3 + 1];
    expect(heightForHead(body, headY)).toBeCloseTo(1.8, 6);
  });

  it('names what was wrong', () => {
    expect(() => new HeightCalibration(body, { seconds: -1 })).toThrow(FlagInputError);
    expect(() => new HeightCalibration(body).add(Number.NaN, 0)).toThrow(/viewerY/);
    expect(() => betasForHeight(body, 1.7, [1, 2, 3, 4, 5, 6, 7, 8, 9, 10])).toThrow(/shape/);
    expect(() => heightForViewer(body, Number.POSITIVE_INFINITY)).toThrow(/viewerY/);
    expect(() => heightForViewer(body, 1.6, undefined, 0.5)).toThrow(/standingEyeRise/);
    expect(() => new HeightCalibration(body, { standingEyeRise: Number.NaN })).toThrow(/options.standingEyeRise/);
  });

  it('reads a set trained on lower-standing bodies taller at the same viewer height', () => {
    const commercial = new HeightCalibration(body, { seconds: 0, standingEyeRise: STANDING_EYE_RISES.commercial });
    const est = commercial.add(1.62, 0);
    expect(est?.height).toBeCloseTo(heightForViewer(body, 1.62, undefined, STANDING_EYE_RISES.commercial), 9);
    expect(est?.height ?? 0).toBeGreaterThan(heightForViewer(body, 1.62) + 0.04);
  });
});

describe('arm span calibration', () => {
  it('measures rest arm spans and solves betas of a height and a span as the Python reference does', () => {
    expect(HEIGHT_SIGMA).toBe(fixture.height_sigma);
    expect(HEIGHT_SIGMAS).toEqual(fixture.height_sigmas);
    expect(HEIGHT_SIGMA).toBe(HEIGHT_SIGMAS.default);
    expect(ARM_SPAN_SIGMA).toBe(fixture.arm_span_sigma);
    fixture.bodies.forEach((b, i) => expect(armSpan(body, b.betas)).toBeCloseTo(fixture.rest_arm_spans[i], 5));
    for (const c of fixture.arm_spans) {
      const betas = betasForHeightAndArmSpan(body, c.height, c.arm_span, { heightSigma: c.height_sigma, armSpanSigma: c.arm_span_sigma });
      for (let i = 0; i < 10; i++) expect(betas[i]).toBeCloseTo(c.betas[i], 4);
      expect(armSpan(body, betas)).toBeCloseTo(c.body_arm_span, 4);
      expect(bodyHeight(body, betas)).toBeCloseTo(c.body_height, 4);
    }
  });

  it('meets both measurements when they are exact, and leans on the likelier one otherwise', () => {
    const exact = betasForHeightAndArmSpan(body, 1.75, 1.4, { heightSigma: 1e-4, armSpanSigma: 1e-4 });
    expect(armSpan(body, exact)).toBeCloseTo(1.4, 3);
    const height = (b: ArrayLike<number>): number => bodyHeight(body, b);
    expect(height(exact)).toBeCloseTo(1.75, 3);
    // A span that says long arms pulls the body taller when the height is the less certain measurement.
    const trustSpan = betasForHeightAndArmSpan(body, 1.7, 1.45, { heightSigma: 0.05, armSpanSigma: 0.005 });
    const trustHeight = betasForHeightAndArmSpan(body, 1.7, 1.45, { heightSigma: 0.005, armSpanSigma: 0.05 });
    expect(height(trustSpan)).toBeGreaterThan(height(trustHeight) + 0.01);
    expect(Math.abs(height(trustHeight) - 1.7)).toBeLessThan(0.01);
    expect(armSpan(body, trustSpan)).toBeCloseTo(1.45, 2);
  });

  it('rejects bad measurements by name', () => {
    expect(() => betasForHeightAndArmSpan(body, Number.NaN, 1.4)).toThrow(FlagInputError);
    expect(() => betasForHeightAndArmSpan(body, 1.7, 0)).toThrow(/armSpan/);
    expect(() => betasForHeightAndArmSpan(body, 1.7, 1.4, { heightSigma: -1 })).toThrow(/errors.heightSigma/);
    expect(() => armSpan(body, [0, 0])).toThrow(/betas/);
  });
});

describe('ArmSpanCalibration', () => {
  it('takes the median wrist distance over its seconds, then holds the estimate', () => {
    const cal = new ArmSpanCalibration({ seconds: 2 });
    let est = null;
    for (let i = 0; i <= 60 && !est; i++) {
      const half = i === 5 ? 0.3 : 0.69; // one arm dropped for a frame
      est = cal.add([half, 1.4, 0.1], [-0.69, 1.4, 0.1], i * (2000 / 60));
    }
    expect(est).not.toBeNull();
    expect(est!.armSpan).toBeCloseTo(1.38, 9);
    expect(est!.samples).toBe(61);
    expect(cal.ready).toBe(true);
    expect(cal.add([5, 0, 0], [-5, 0, 0], 5000)!.armSpan).toBeCloseTo(1.38, 9);
    cal.reset();
    expect(cal.ready).toBe(false);
    expect(cal.estimate()).toBeNull();
  });

  it('rejects bad samples by name and keeps what it had', () => {
    const cal = new ArmSpanCalibration();
    cal.add([0.7, 1.4, 0], [-0.7, 1.4, 0], 0);
    expect(() => cal.add([0.7, Number.NaN, 0], [-0.7, 1.4, 0], 10)).toThrow(/leftWrist: component y/);
    expect(() => cal.add([0.7, 1.4, 0], [-0.7, 1.4], 10)).toThrow(/rightWrist/);
    expect(() => cal.add([0.7, 1.4, 0], [-0.7, 1.4, 0], Number.NaN)).toThrow(/time/);
    expect(() => new ArmSpanCalibration({ seconds: -1 })).toThrow(/options.seconds/);
    expect(cal.estimate()).toEqual({ armSpan: 1.4, samples: 1 });
  });

  it('reads wrists as {x, y, z} too, as WebXR positions are', () => {
    const cal = new ArmSpanCalibration();
    cal.add({ x: 0.7, y: 1.4, z: 0 }, [-0.7, 1.4, 0], 0);
    expect(cal.estimate()).toEqual({ armSpan: 1.4, samples: 1 });
    expect(() => cal.add({ x: 0.7, y: 1.4 } as never, [-0.7, 1.4, 0], 10)).toThrow(/leftWrist: component z/);
  });
});
