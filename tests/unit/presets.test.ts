// The demo's presets solved by the trained model alone (no IK, no fitting): each tracked wrist must land
// near its tracker. These are the poses a new user tries first.
import { afterAll, beforeAll, describe, expect, it } from 'vitest';
import { presetPoses } from '../../web/demo/presets.js';
import type { PresetName } from '../../web/demo/panel.js';
import { FlagAvatar, type SolvedPose } from '../../web/src/index.js';
import { modelBaseUrl } from './avatar-helpers.js';
import { distance as dist, jointAt } from './points.js';

const PRESETS: PresetName[] = ['tpose', 'reachUp', 'reachDown', 'handsOnHips', 'wave'];
const WRIST_TOLERANCE_M = 0.08;

describe('demo presets, trained model without IK', () => {
  let avatar: FlagAvatar;
  let rest: ArrayLike<number>;
  beforeAll(async () => {
    avatar = await FlagAvatar.create({ modelBaseUrl });
    rest = avatar.body.restJoints(new Array(10).fill(0));
  });
  afterAll(async () => {
    await avatar?.dispose();
  });

  const solveAndCheck = async (name: PresetName): Promise<void> => {
    const trackers = presetPoses(name, rest);
    const r = await avatar.solve(trackers);
    expect(r.status).toBe('ok');
    const pose = r as SolvedPose;
    for (const [hand, joint] of [['leftHand', 20], ['rightHand', 21]] as const) {
      const miss = dist(jointAt(pose.joints, joint), trackers[hand].position);
      expect(miss, `${name} ${hand} misses its tracker by ${(miss * 100).toFixed(1)} cm`).toBeLessThan(WRIST_TOLERANCE_M);
    }
  };

  it.each(PRESETS)('%s: both wrists within 8 cm of their trackers', solveAndCheck);

  // Each wrist tracker must be within 98 % of the head-to-shoulder distance plus the straight arm from
  // the head tracker, the reach of a rigid trunk: at 100 % one pose reaches it (the arm straight along
  // the line from the head to the shoulder), which tests the edge of the body's reach, not the model.
  // A hand hanging straight down (wave's left) is at 96 %.
  it.each(PRESETS)('%s: each wrist tracker is within reach of the head tracker', (name) => {
    const at = (j: number): number[] => jointAt(rest, j);
    const trackers = presetPoses(name, rest);
    for (const [hand, shoulder, elbow, wrist] of [['leftHand', 16, 18, 20], ['rightHand', 17, 19, 21]] as const) {
      const reach = dist(at(15), at(shoulder)) + dist(at(shoulder), at(elbow)) + dist(at(elbow), at(wrist));
      const d = dist(trackers.head.position, trackers[hand].position);
      expect(d, `${name} ${hand}: ${d.toFixed(3)} m from the head, reach ${reach.toFixed(3)} m`).toBeLessThan(reach * 0.98);
    }
  });
});
