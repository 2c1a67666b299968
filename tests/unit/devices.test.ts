import { describe, expect, it } from 'vitest';
import {
  applyOffset,
  GENERIC_PROFILE,
  GRIP_GEOMETRY,
  gripOffset,
  selectHandOffset,
  VIEWER_TO_HEAD,
  viewerOffset,
  XrTracking,
  type XrFrameLike,
  type XrInputSourceLike,
} from '../../web/src/devices/index.js';
import { FlagInputError } from '../../web/src/errors/flag-errors.js';
import { quaternionToMatrix } from '../../web/src/math/rotations.js';

const C45 = Math.SQRT1_2;
/** The Quest grip-to-wrist the demo used (columns = wrist axes in grip coordinates). */
const QUEST = {
  left: { r: [0, -1, 0, C45, 0, C45, -C45, 0, C45], p: [0, 0.07 * C45, 0.07 * C45] },
  right: { r: [0, 1, 0, -C45, 0, C45, C45, 0, C45], p: [0, 0.07 * C45, 0.07 * C45] },
};

function matrixOf(q: ArrayLike<number>): number[] {
  const m = new Float64Array(9);
  quaternionToMatrix(q, 0, m, 0);
  return Array.from(m);
}
const col = (m: number[], c: number): number[] => [m[c], m[3 + c], m[6 + c]];

describe('device offset table', () => {
  it('covers the common WebXR profiles and hand tracking', () => {
    for (const id of ['oculus-touch-v2', 'oculus-touch-v3', 'meta-quest-touch-plus', 'htc-vive', 'valve-index', GENERIC_PROFILE]) {
      expect(GRIP_GEOMETRY[id]).toBeDefined();
    }
    expect(selectHandOffset([], 'left', 'wrist')).toEqual({ offset: { position: [0, 0, 0], quaternion: [0, 0, 0, 1] }, profile: 'wrist', overridden: false });
  });

  it('reproduces the Quest Touch offset the demo used', () => {
    for (const hand of ['left', 'right'] as const) {
      const off = gripOffset(GRIP_GEOMETRY['oculus-touch-v3'], hand);
      const m = matrixOf(off.quaternion as number[]);
      for (let k = 0; k < 9; k++) expect(m[k]).toBeCloseTo(QUEST[hand].r[k], 9);
      for (let k = 0; k < 3; k++) expect((off.position as number[])[k]).toBeCloseTo(QUEST[hand].p[k], 9);
    }
  });

  it('ideal grip: fingers square to the handle, the back of the hand on grip +X (right) / -X (left)', () => {
    for (const hand of ['left', 'right'] as const) {
      const m = matrixOf(gripOffset(GRIP_GEOMETRY[GENERIC_PROFILE], hand).quaternion as number[]);
      // Wrist -Z (to the fingers) is grip -Y, square to the handle (grip Z); wrist +Y is the back of the hand.
      expect(col(m, 2).map((v) => Math.round(v))).toEqual([0, 1, 0]);
      expect(col(m, 1).map((v) => Math.round(v))).toEqual(hand === 'right' ? [1, 0, 0] : [-1, 0, 0]);
      // A proper rotation.
      const det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) + m[2] * (m[3] * m[7] - m[4] * m[6]);
      expect(det).toBeCloseTo(1, 9);
    }
  });
});

describe('offset selection from XRInputSource.profiles', () => {
  it('takes the first known id, most specific first, and falls back to the generic grip', () => {
    expect(selectHandOffset(['meta-quest-touch-plus', 'oculus-touch-v3', 'generic-trigger-squeeze-thumbstick'], 'left', 'grip').profile).toBe('meta-quest-touch-plus');
    expect(selectHandOffset(['some-new-controller', 'htc-vive', 'generic-trigger-squeeze-touchpad'], 'right', 'grip').profile).toBe('htc-vive');
    expect(selectHandOffset(['acme-x', 'generic-trigger-squeeze-thumbstick'], 'right', 'grip').profile).toBe(GENERIC_PROFILE);
    const none = selectHandOffset(['acme-x'], 'right', 'grip');
    expect(none.profile).toBeNull();
    expect(none.offset).toEqual(gripOffset(GRIP_GEOMETRY[GENERIC_PROFILE], 'right'));
  });

  it('user overrides win, per hand or for both, and for the wrist joint', () => {
    const mine = { position: [0, 0.05, 0.01], quaternion: [0, 0, 0, 1] };
    const overrides = { 'acme-x': mine, 'htc-vive': { right: mine }, wrist: { position: [0, 0, 0.02] } };
    expect(selectHandOffset(['acme-x'], 'left', 'grip', overrides)).toEqual({ offset: mine, profile: 'acme-x', overridden: true });
    expect(selectHandOffset(['htc-vive'], 'right', 'grip', overrides).overridden).toBe(true);
    // Only the right hand was overridden: the left one keeps the table's entry.
    expect(selectHandOffset(['htc-vive'], 'left', 'grip', overrides)).toEqual({ offset: gripOffset(GRIP_GEOMETRY['htc-vive'], 'left'), profile: 'htc-vive', overridden: false });
    expect(selectHandOffset([], 'left', 'wrist', overrides).offset).toEqual({ position: [0, 0, 0.02] });
  });
});

/** A fake XRFrame: poses by space token. */
function fakeFrame(poses: Map<unknown, { p: number[]; q: number[] }>, time?: number): XrFrameLike {
  const pose = (space: unknown) => {
    const v = poses.get(space);
    if (!v) return null;
    return { transform: { position: { x: v.p[0], y: v.p[1], z: v.p[2] }, orientation: { x: v.q[0], y: v.q[1], z: v.q[2], w: v.q[3] } } };
  };
  return {
    predictedDisplayTime: time,
    getViewerPose: (s: never) => pose(`viewer:${String(s)}`),
    getPose: (s: never) => pose(s),
    getJointPose: (j: never) => pose(j),
  } as XrFrameLike;
}

describe('XrTracking (the WebXR adapter)', () => {
  const qTurn = [0, Math.sin(0.3), 0, Math.cos(0.3)];
  it('applies the selected grip offset to controllers and none to hand-tracking wrists', () => {
    const leftGrip = { id: 'lg' }, rightWrist = { id: 'rw' };
    const poses = new Map<unknown, { p: number[]; q: number[] }>([
      ['viewer:ref', { p: [0, 1.6, 0], q: [0, 0, 0, 1] }],
      [leftGrip, { p: [-0.2, 1.1, -0.3], q: qTurn }],
      [rightWrist, { p: [0.2, 1.1, -0.3], q: qTurn }],
    ]);
    const sources: XrInputSourceLike[] = [
      { handedness: 'left', profiles: ['oculus-touch-v3', 'generic-trigger-squeeze-thumbstick'], gripSpace: leftGrip, hand: null },
      { handedness: 'right', profiles: ['generic-hand'], gripSpace: null, hand: { get: () => rightWrist } },
      { handedness: 'none', profiles: [], gripSpace: { id: 'gaze' } },
    ];
    const xr = new XrTracking();
    const out = xr.read(fakeFrame(poses, 1234.5), 'ref', sources);
    expect(out).not.toBeNull();
    if (!out) return;
    expect(out.time).toBe(1234.5);
    expect(out.sources).toEqual({ left: { space: 'grip', profile: 'oculus-touch-v3' }, right: { space: 'wrist', profile: 'wrist' } });
    const expected = applyOffset({ position: [-0.2, 1.1, -0.3], quaternion: qTurn as [number, number, number, number] }, gripOffset(GRIP_GEOMETRY['oculus-touch-v3'], 'left'));
    expect(out.input.leftHand).toEqual(expected);
    // The wrist sits 7 cm from the fist.
    const lh = out.input.leftHand as { position: number[] };
    expect(Math.hypot(lh.position[0] + 0.2, lh.position[1] - 1.1, lh.position[2] + 0.3)).toBeCloseTo(0.07, 9);
    const rh = out.input.rightHand as { position: number[]; quaternion: number[] };
    expect(rh.position).toEqual([0.2, 1.1, -0.3]);
    for (let k = 0; k < 4; k++) expect(rh.quaternion[k]).toBeCloseTo(qTurn[k], 12);
  });

  it('reports a lost hand as untracked and no frame without a viewer pose', () => {
    const xr = new XrTracking({ preferHandTracking: false });
    const poses = new Map<unknown, { p: number[]; q: number[] }>([['viewer:ref', { p: [0, 1.6, 0], q: [0, 0, 0, 1] }]]);
    const out = xr.read(fakeFrame(poses), 'ref', [{ handedness: 'left', profiles: ['htc-vive'], gripSpace: { id: 'lost' } }]);
    expect(out?.input.leftHand).toBeNull();
    expect(out?.input.rightHand).toBeNull();
    expect(typeof out?.time).toBe('number');
    expect(xr.read(fakeFrame(new Map()), 'ref', [])).toBeNull();
  });

  it('rejects malformed overrides with the field named', () => {
    expect(() => new XrTracking({ offsets: { 'htc-vive': { position: [0, Number.NaN, 0] } } })).toThrow(FlagInputError);
    const err = (() => {
      try {
        new XrTracking({ offsets: { 'htc-vive': { left: { quaternion: [0, 0, 0, 0] } } } });
      } catch (e) {
        return e;
      }
      return null;
    })();
    expect(err).toBeInstanceOf(FlagInputError);
    expect((err as FlagInputError).field).toBe('options.offsets["htc-vive"].left.quaternion');
    expect(() => new XrTracking({ offsets: { x: 3 as never } })).toThrow(/options\.offsets/);
  });

  it('moves the viewer to the head joint, below and behind the eyes, scaled with the height', () => {
    const turn = [0, Math.sin(Math.PI / 4), 0, Math.cos(Math.PI / 4)]; // facing -x (a quarter turn left)
    const poses = new Map<unknown, { p: number[]; q: number[] }>([['viewer:ref', { p: [0.5, 1.6, -0.2], q: turn }]]);
    const out = new XrTracking().read(fakeFrame(poses), 'ref', []);
    expect(out?.viewer.position).toEqual([0.5, 1.6, -0.2]);
    const head = out?.input.head.position as number[];
    // Viewer coordinates (0, -4.1, +8.1 cm) turned a quarter left: +z of the viewer is world +x.
    expect(head[0]).toBeCloseTo(0.5 + VIEWER_TO_HEAD[2], 9);
    expect(head[1]).toBeCloseTo(1.6 + VIEWER_TO_HEAD[1], 9);
    expect(head[2]).toBeCloseTo(-0.2, 9);
    expect(out?.input.head.quaternion).toEqual(turn);
    const tall = new XrTracking({ height: 1.9 });
    const h = (tall.read(fakeFrame(poses), 'ref', [])?.input.head.position as number[])[1];
    expect(h).toBeCloseTo(1.6 + (viewerOffset(1.9).position as number[])[1], 9);
    expect(h).toBeLessThan(head[1]);
    tall.setHeight(1.6972);
    expect(tall.read(fakeFrame(poses), 'ref', [])?.input.head.position).toEqual(head);
  });

  it('takes the viewer as the head joint with viewerOffset null, and keeps a custom offset when the height changes', () => {
    const poses = new Map<unknown, { p: number[]; q: number[] }>([['viewer:ref', { p: [0, 1.6, 0], q: [0, 0, 0, 1] }]]);
    expect(new XrTracking({ viewerOffset: null }).read(fakeFrame(poses), 'ref', [])?.input.head.position).toEqual([0, 1.6, 0]);
    const custom = new XrTracking({ viewerOffset: { position: [0, -0.05, 0.1] } });
    custom.setHeight(1.5);
    const p = custom.read(fakeFrame(poses), 'ref', [])?.input.head.position as number[];
    expect(p[1]).toBeCloseTo(1.55, 12);
    expect(p[2]).toBeCloseTo(0.1, 12);
    expect(() => new XrTracking({ height: 12 })).toThrow(/options\.height/);
    expect(() => custom.setHeight(Number.NaN)).toThrow(FlagInputError);
    expect(() => new XrTracking({ viewerOffset: { position: [0, Number.NaN, 0] } })).toThrow(/options\.viewerOffset\.position/);
  });
});
