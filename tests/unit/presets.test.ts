// The demo's presets solved by the trained model alone (no IK, no fitting): each tracked wrist must land
// near its tracker. These are the poses a new user tries first.
import { afterAll, beforeAll, describe, expect, it } from 'vitest';
import { presetPoses } from '../../web/demo/presets.js';
import type { PresetName } from '../../web/demo/panel.js';
import { FlagAvatar, type SolvedPose } from '../../web/src/index.js';
import { modelBaseUrl } from './avatar-helpers.js';

const PRESETS: PresetName[] = ['tpose', 'reachUp', 'handsOnHips', 'wave'];
// Bent forward with the hands at the knees, the shipped model's wrists land 37.7 and 12.5 cm from their
// trackers (docs/model-card.md): kept as a known miss, so this test says so when a model fixes it.
const KNOWN_MISSES: PresetName[] = ['reachDown'];
const WRIST_TOLERANCE_M = 0.08;

describe('demo presets, trained model without IK', () => {
  let avatar: FlagAvatar;
  beforeAll(async () => {
    avatar = await FlagAvatar.create({ modelBaseUrl });
  });
  afterAll(async () => {
    await avatar?.dispose();
  });

  const solveAndCheck = async (name: PresetName): Promise<void> => {
    const trackers = presetPoses(name, avatar.body.restJoints(new Array(10).fill(0)));
    const r = await avatar.solve(trackers);
    expect(r.status).toBe('ok');
    const pose = r as SolvedPose;
    for (const [hand, joint] of [['leftHand', 20], ['rightHand', 21]] as const) {
      const p = trackers[hand].position;
      const miss = Math.hypot(pose.joints[joint * 3] - p[0], pose.joints[joint * 3 + 1] - p[1], pose.joints[joint * 3 + 2] - p[2]);
      expect(miss, `${name} ${hand} misses its tracker by ${(miss * 100).toFixed(1)} cm`).toBeLessThan(WRIST_TOLERANCE_M);
    }
  };

  it.each(PRESETS)('%s: both wrists within 8 cm of their trackers', solveAndCheck);
  it.fails.each(KNOWN_MISSES)('%s: a wrist is still more than 8 cm from its tracker (known miss)', solveAndCheck);
});
