// solve({ feet: 'plant' }) on the shipped models: planted feet hold still while the body sways, a walk
// alternates planted and swinging feet above the floor, and reset(), teleports, gaps and over-stretched
// legs let go. What is asserted holds for any reasonable model.
import { afterAll, beforeAll, describe, expect, it } from 'vitest';
import { type ContactSource, FlagAvatar, type FootContacts, type SolvedPose, type TrackingInput } from '../../web/src/index.js';
import { FlagInputError } from '../../web/src/errors/flag-errors.js';
import { SOLE_HEIGHTS } from '../../web/src/feet/index.js';
import { modelBaseUrl, ok, thrown } from './avatar-helpers.js';
import { distance, jointAt } from './points.js';

const ANKLES = { left: 7, right: 8 } as const;
const FEET = { left: 10, right: 11 } as const;
const DT = 1000 / 30;

/** A person at (x, ., z) facing -Z, hands in front, head at height y. */
function person(x: number, y: number, z: number): TrackingInput {
  return {
    head: { position: [x, y, z], quaternion: [0, 0, 0, 1] },
    leftHand: { position: [x - 0.25, y - 0.52, z - 0.3], quaternion: [0, 0, 0, 1] },
    rightHand: { position: [x + 0.25, y - 0.52, z - 0.3], quaternion: [0, 0, 0, 1] },
  };
}

/** Lowest sole point of both feet above the floor (y = 0). */
function lowestSole(r: SolvedPose): number {
  let low = Infinity;
  for (const side of ['left', 'right'] as const) {
    low = Math.min(low, r.joints[ANKLES[side] * 3 + 1] - SOLE_HEIGHTS.ankle, r.joints[FEET[side] * 3 + 1] - SOLE_HEIGHTS.foot);
  }
  return low;
}

/** Contacts the test decides, frame by frame. */
class Scripted implements ContactSource {
  next: FootContacts = { left: 1, right: 1 };
  resets = 0;
  estimate(): FootContacts {
    return this.next;
  }
  reset(): void {
    this.resets++;
  }
}

describe("solve({ feet: 'plant' })", () => {
  let avatar: FlagAvatar;
  let scripted: FlagAvatar;
  const source = new Scripted();
  beforeAll(async () => {
    avatar = await FlagAvatar.create({ modelBaseUrl, warmup: 0 });
    scripted = await FlagAvatar.create({ modelBaseUrl, warmup: 0, feet: { contactSource: source } });
  });
  afterAll(async () => {
    await avatar.dispose();
    await scripted.dispose();
  });

  it('keeps both feet within 1 cm for 10 s of a body standing still, the head swaying 5 cm', async () => {
    avatar.reset();
    const seen: Record<'left' | 'right', number[][]> = { left: [], right: [] };
    let low = Infinity;
    for (let i = 0; i < 300; i++) {
      const t = i * DT;
      const sway = 0.05 * Math.sin((2 * Math.PI * t) / 4000);
      const r = ok(await avatar.solve(person(0.3 + sway, 1.62, -0.5), { feet: 'plant', fit: 'ik', time: t, seed: 1 }));
      expect(r.contacts).not.toBeNull();
      expect(r.feet?.left.planted && r.feet.right.planted).toBe(true);
      for (const side of ['left', 'right'] as const) seen[side].push(jointAt(r.joints, ANKLES[side]));
      low = Math.min(low, lowestSole(r));
    }
    for (const side of ['left', 'right'] as const) {
      const first = seen[side][0];
      expect(Math.max(...seen[side].map((p) => distance(p, first)))).toBeLessThan(0.01);
    }
    expect(low).toBeGreaterThan(-1e-4);
  });

  it('is off by default: the model body, no contacts', async () => {
    const r = ok(await avatar.solve(person(0.3, 1.62, -0.5), { seed: 1 }));
    expect(r.contacts).toBeNull();
    expect(r.feet).toBeNull();
  });

  it('a walk alternates planted and swinging feet and keeps every sole point above the floor', async () => {
    scripted.reset();
    const states: string[] = [];
    let low = Infinity;
    let drift = 0;
    const heldAt: Record<'left' | 'right', number[] | null> = { left: null, right: null };
    // 0.6 m/s forward (-Z), a step every 0.5 s, the head bobbing 3 cm; contacts follow the gait with a
    // short double support.
    for (let i = 0; i < 120; i++) {
      const t = i * DT;
      const phase = (t / 1000 / 0.5) % 2;
      source.next = { left: phase < 1.1 ? 1 : 0, right: phase >= 0.9 || phase < 0.1 ? 1 : 0 };
      const bob = 0.015 * Math.cos(2 * Math.PI * (t / 500));
      const r = ok(await scripted.solve(person(0.3, 1.62 + bob, -0.5 - 0.6 * (t / 1000)), { feet: 'plant', time: t, seed: 1 }));
      low = Math.min(low, lowestSole(r));
      const f = r.feet!;
      states.push(`${f.left.planted ? 'L' : '-'}${f.right.planted ? 'R' : '-'}`);
      for (const side of ['left', 'right'] as const) {
        const p = jointAt(r.joints, ANKLES[side]);
        if (f[side].planted && heldAt[side] !== null) drift = Math.max(drift, Math.hypot(p[0] - heldAt[side]![0], p[2] - heldAt[side]![2]));
        heldAt[side] = f[side].planted ? (heldAt[side] ?? p) : null;
      }
    }
    expect(low).toBeGreaterThan(-1e-4);
    // Both single supports occur, in turn.
    const runs = states.filter((s, i) => i === 0 || s !== states[i - 1]);
    expect(runs.filter((s) => s === 'L-').length).toBeGreaterThanOrEqual(2);
    expect(runs.filter((s) => s === '-R').length).toBeGreaterThanOrEqual(2);
    // A planted foot does not slide horizontally.
    expect(drift).toBeLessThan(0.005);
  });

  it('reset(), a teleport and a tracking gap release the planted feet', async () => {
    avatar.reset();
    let t = 0;
    const solve = async (input: TrackingInput) => ok(await avatar.solve(input, { feet: 'plant', time: (t += DT), seed: 1 }));
    for (let i = 0; i < 5; i++) await solve(person(0.3, 1.62, -0.5));
    avatar.reset();
    const afterReset = await solve(person(0.3, 1.62, -0.5));
    expect(afterReset.feet).toMatchObject({ restart: 'reset', left: { released: 'reset' }, right: { released: 'reset' } });
    await solve(person(0.3, 1.62, -0.5));
    const jumped = await solve(person(2.3, 1.62, -0.5));
    expect(jumped.feet).toMatchObject({ restart: 'teleport', left: { released: 'teleport' } });
    // The feet come along: planted again, under the new head.
    expect(Math.abs(jumped.joints[ANKLES.left * 3] - 2.2)).toBeLessThan(0.3);
    t += 2000;
    const late = await solve(person(2.3, 1.62, -0.5));
    expect(late.feet).toMatchObject({ restart: 'gap', right: { released: 'gap' } });
  });

  it('lowers the body for a planted leg, and lets go of a leg that would stretch beyond its length', async () => {
    scripted.reset();
    source.next = { left: 1, right: 1 };
    let t = 0;
    let stretched: SolvedPose | null = null;
    let maxDrop = 0;
    // The head rises 2 cm a frame: a jump the planted legs cannot follow.
    for (let i = 0; i < 20 && stretched === null; i++) {
      const r = ok(await scripted.solve(person(0.3, 1.62 + 0.02 * i, -0.5), { feet: 'plant', time: (t += DT), seed: 1 }));
      maxDrop = Math.max(maxDrop, r.feet!.pelvisDrop);
      if (r.feet!.left.released === 'stretch' || r.feet!.right.released === 'stretch') stretched = r;
    }
    expect(stretched).not.toBeNull();
    expect(maxDrop).toBeGreaterThan(0);
    expect(maxDrop).toBeLessThanOrEqual(0.15 + 1e-9);
    // Released feet blend back to the model's over releaseTime, then stay free while over-stretched.
    const next = ok(await scripted.solve(person(0.3, 2.1, -0.5), { feet: 'plant', time: (t += DT), seed: 1 }));
    const side = stretched!.feet!.left.released === 'stretch' ? 'left' : 'right';
    expect(next.feet![side].weight).toBeLessThan(1);
  });

  it('takes per-frame contacts from the caller and checks its options', async () => {
    const r = ok(await avatar.solve(person(0.3, 1.62, -0.5), { feet: 'plant', contacts: { left: 0, right: 0.9 }, seed: 1 }));
    expect(r.contacts).toEqual({ left: 0, right: 0.9 });
    expect(r.feet!.right.planted).toBe(true);
    await expect(avatar.solve(person(0.3, 1.62, -0.5), { feet: 'walk' as 'plant' })).rejects.toMatchObject({ field: 'options.feet' });
    await expect(avatar.solve(person(0.3, 1.62, -0.5), { feet: 'plant', contacts: { left: 2, right: 0 } })).rejects.toMatchObject({ field: 'options.contacts.left' });
    await expect(avatar.solve(person(0.3, 1.62, -0.5), { contacts: { left: 1, right: 0 } })).rejects.toMatchObject({ field: 'options.contacts' });
    await expect(avatar.solveBatch([person(0.3, 1.62, -0.5)], { feet: 'plant' })).rejects.toBeInstanceOf(FlagInputError);
    const bad = [
      [{ floorHeight: Number.NaN }, 'options.feet.floorHeight'],
      [{ releaseTime: -1 }, 'options.feet.releaseTime'],
      [{ stretchLimit: 1.5 }, 'options.feet.stretchLimit'],
      [{ dropTime: -1 }, 'options.feet.dropTime'],
      [{ softReach: 1.5 }, 'options.feet.softReach'],
      [{ touchdownLead: -0.05 }, 'options.feet.touchdownLead'],
      [{ contactOn: 0.3, contactOff: 0.5 }, 'options.feet.contactOff'],
      [{ contactSource: {} as ContactSource }, 'options.feet.contactSource'],
    ] as const;
    for (const [feet, field] of bad) {
      const e = await FlagAvatar.create({ modelBaseUrl, warmup: 0, feet }).then(() => null, (x: unknown) => x);
      expect(e).toBeInstanceOf(FlagInputError);
      expect((e as FlagInputError).field).toBe(field);
    }
    void thrown;
  });

  it('a raised floor keeps the soles above it', async () => {
    const raised = await FlagAvatar.create({ modelBaseUrl, warmup: 0, feet: { floorHeight: 0.05 } });
    try {
      let low = Infinity;
      for (let i = 0; i < 10; i++) {
        const r = ok(await raised.solve(person(0.3, 1.62, -0.5), { feet: 'plant', time: i * DT, seed: 1 }));
        low = Math.min(low, lowestSole(r) - 0.05);
      }
      expect(low).toBeGreaterThan(-1e-4);
    } finally {
      await raised.dispose();
    }
  });
});
