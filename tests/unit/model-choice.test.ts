// The shipped model sets: the default weights, the commercial-use ones (trained without the CC BY-NC
// data), the temporal ones and the commercial-use temporal ones, chosen with create({ model }).
import { existsSync, readdirSync } from 'node:fs';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { FlagAvatar, FlagInputError, MODEL_FOLDERS, MODEL_SETS, type SolvedPose, type TrackingInput } from '../../web/src/index.js';
import { modelBaseUrl, modelsDir } from './avatar-helpers.js';

const standing: TrackingInput = {
  head: { position: [0, 1.62, 0], quaternion: [0, 0, 0, 1] },
  leftHand: { position: [-0.25, 1.1, -0.3], quaternion: [0, 0, 0, 1] },
  rightHand: { position: [0.25, 1.1, -0.3], quaternion: [0, 0, 0, 1] },
};

describe('create({ model })', () => {
  it("loads the commercial-use weights from commercial/, sharing the default set's body", async () => {
    const def = await FlagAvatar.create({ modelBaseUrl, warmup: 0 });
    const com = await FlagAvatar.create({ modelBaseUrl, model: 'commercial', warmup: 0 });
    try {
      expect(com.manifest.modelVersion).not.toBe(def.manifest.modelVersion);
      expect(com.manifest.bodyVersion).toBe(def.manifest.bodyVersion);
      const a = (await def.solve(standing)) as SolvedPose;
      const b = (await com.solve(standing)) as SolvedPose;
      expect(a.status).toBe('ok');
      expect(b.status).toBe('ok');
      // Different weights, same body under the same head.
      expect(Array.from(b.pose)).not.toEqual(Array.from(a.pose));
      for (let k = 0; k < 3; k++) expect(b.joints[45 + k]).toBeCloseTo(a.joints[45 + k], 5);
    } finally {
      await def.dispose();
      await com.dispose();
    }
  });

  it('loads the temporal set from temporal/: a window of history, reported per solve', async () => {
    const tem = await FlagAvatar.create({ modelBaseUrl, model: 'temporal', warmup: 0 });
    try {
      expect(tem.temporal).not.toBeNull();
      expect(tem.temporal?.window).toBeGreaterThan(1);
      const first = (await tem.solve(standing, { time: 0 })) as SolvedPose;
      const second = (await tem.solve(standing, { time: 40 })) as SolvedPose;
      expect(first.status).toBe('ok');
      expect(first.temporal?.validSlots).toBe(1);
      expect(second.temporal?.validSlots).toBe(2);
    } finally {
      await tem.dispose();
    }
  });

  it('every set MODEL_SETS names ships in its folder and loads by name; every folder is a named set', async () => {
    const folders = readdirSync(modelsDir, { withFileTypes: true }).filter((e) => e.isDirectory()).map((e) => `${e.name}/`);
    expect(folders.sort()).toEqual(Object.values(MODEL_FOLDERS).filter((f) => f !== '').sort());
    const versions = new Set<string>();
    for (const model of MODEL_SETS) {
      expect(existsSync(join(modelsDir, MODEL_FOLDERS[model], 'manifest.json'))).toBe(true);
      const avatar = await FlagAvatar.create({ modelBaseUrl, model, warmup: 0 });
      try {
        versions.add(avatar.manifest.modelVersion);
        expect(avatar.temporal !== null).toBe(model.includes('temporal'));
        expect(((await avatar.solve(standing, { time: 0 })) as SolvedPose).status).toBe('ok');
      } finally {
        await avatar.dispose();
      }
    }
    expect(versions.size).toBe(MODEL_SETS.length); // four sets of weights, not one under four names
  });

  it('rejects an unknown model set, naming the option', async () => {
    const e = await FlagAvatar.create({ modelBaseUrl, model: 'research' as 'default' }).catch((err: unknown) => err);
    expect(e).toBeInstanceOf(FlagInputError);
    expect((e as FlagInputError).field).toBe('options.model');
  });
});
