// Your own character in the demo under the IWER emulated Quest 3: load a VRM through the file picker,
// drive it from scripted controllers in VR, record a take, play it back, and download it as .glb and
// .bvh; the .glb re-imports with three.js's GLTFLoader with one track per bone and the take's duration.
import { readFileSync } from 'node:fs';
import { resolve } from 'node:path';
import type { XRDevice } from 'iwer';
import type { Download, Page } from 'playwright-core';
import { Vector3 } from 'three';
import { BVHLoader } from 'three/examples/jsm/loaders/BVHLoader.js';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { describe, expect, it } from 'vitest';
import { JOINT_NAMES, JOINT_PARENTS } from '../../web/src/body/skeleton.js';
import { type DemoSnapshot, settled, snapshot, useDemoPage } from './support/demo.js';

const vrmFile = resolve(import.meta.dirname, '../../public/characters/flag-body.vrm');

async function placeController(page: Page, side: 'left' | 'right', p: [number, number, number]): Promise<void> {
  await page.evaluate(
    ([s, pos]) => {
      const device = window.__flagDemo?.emulator as XRDevice | null;
      device?.controllers[s]?.position.set(pos[0], pos[1], pos[2]);
    },
    [side, p] as const,
  );
}

/** Mean angle (degrees) between the character's bones and the solved body's, over every joint with a bone. */
function boneAngle(s: DemoSnapshot): number {
  const c = s.character.joints ?? [];
  const j = s.joints ?? [];
  const errs: number[] = [];
  for (let k = 1; k < 22; k++) {
    const p = JOINT_PARENTS[k];
    const a = new Vector3(c[3 * k] - c[3 * p], c[3 * k + 1] - c[3 * p + 1], c[3 * k + 2] - c[3 * p + 2]);
    const b = new Vector3(j[3 * k] - j[3 * p], j[3 * k + 1] - j[3 * p + 1], j[3 * k + 2] - j[3 * p + 2]);
    if (Number.isFinite(a.x)) errs.push((a.angleTo(b) * 180) / Math.PI);
  }
  return errs.reduce((x, e) => x + e, 0) / errs.length;
}

async function downloaded(page: Page, button: string): Promise<{ name: string; bytes: Buffer }> {
  const [download] = (await Promise.all([page.waitForEvent('download', { timeout: 30_000 }), page.click(button)])) as [Download, void];
  const path = await download.path();
  return { name: download.suggestedFilename(), bytes: readFileSync(path) };
}

describe('demo page: your own character (VRM) in WebXR, recorded and exported', () => {
  let page: Page;
  let errors: string[];
  useDemoPage('?iwer', (demo) => ({ page, errors } = demo));

  it('loads a VRM by the file picker; it replaces the built-in body and follows the solved pose', async () => {
    await page.setInputFiles('#character-file', vrmFile);
    await page.waitForFunction(() => window.__flagDemo?.snapshot().character.kind === 'vrm', undefined, { timeout: 30_000 });
    const s = await settled(page);
    expect(s.character.name).toBe('flag-body.vrm');
    expect(s.visible.desktop).toBe(false);
    expect(boneAngle(s)).toBeLessThan(2);
  });

  it('in VR the scripted controllers drive the VRM and a take records; back on the desktop it plays back', async () => {
    await page.click('#enter-vr');
    await page.waitForFunction(() => window.__flagDemo?.snapshot().xr.presenting === true, undefined, { timeout: 30_000 });
    await settled(page);
    // IWER's emulated session covers the page with its canvas: the panel gets the click directly, as the
    // desktop window of a tethered headset would.
    await page.dispatchEvent('#record', 'click');
    const path: Array<[number, number, number]> = [
      [0.25, 1.1, -0.3],
      [0.35, 1.3, -0.35],
      [0.45, 1.5, -0.35],
      [0.3, 1.2, -0.25],
    ];
    let last: DemoSnapshot | null = null;
    let first: DemoSnapshot | null = null;
    for (const p of path) {
      await placeController(page, 'right', p);
      await placeController(page, 'left', [-p[0], 2.2 - p[1], p[2]]);
      last = await settled(page);
      first ??= last;
    }
    const s = last as DemoSnapshot;
    expect(s.character.recording).toBe(true);
    // The character's right wrist moved with the controller and its bones follow the solved body.
    const wrist = (x: DemoSnapshot) => new Vector3().fromArray(x.character.joints ?? [], 21 * 3);
    expect(wrist(s).distanceTo(wrist(first as DemoSnapshot))).toBeGreaterThan(0.02);
    expect(boneAngle(s)).toBeLessThan(2);
    await page.dispatchEvent('#record', 'click');
    const stopped = await snapshot(page);
    expect(stopped.character.recording).toBe(false);
    expect(stopped.character.take?.frames).toBeGreaterThanOrEqual(path.length);
    expect(stopped.character.take?.duration).toBeGreaterThan(0);
    await page.evaluate(() => window.__flagDemo?.exitXR());
    await page.waitForFunction(() => window.__flagDemo?.snapshot().xr.presenting === false, undefined, { timeout: 20_000 });

    await page.click('#play');
    await page.waitForFunction(() => window.__flagDemo?.snapshot().character.playing === true, undefined, { timeout: 10_000 });
    await page.waitForFunction(() => window.__flagDemo?.snapshot().character.playing === false, undefined, { timeout: 30_000 });
  });

  it('downloads the take as .glb (re-imported: one track per bone plus the hips position, the take duration) and .bvh', async () => {
    const take = (await snapshot(page)).character.take;
    expect(take).not.toBeNull();
    const glb = await downloaded(page, '#download-glb');
    expect(glb.name).toMatch(/\.glb$/);
    const buffer = glb.bytes.buffer.slice(glb.bytes.byteOffset, glb.bytes.byteOffset + glb.bytes.byteLength) as ArrayBuffer;
    const gltf = await new GLTFLoader().parseAsync(buffer, '');
    expect(gltf.animations).toHaveLength(1);
    expect(gltf.animations[0].tracks).toHaveLength(JOINT_NAMES.length + 1);
    expect(gltf.animations[0].duration).toBeCloseTo(take?.duration ?? -1, 3);

    const bvh = await downloaded(page, '#download-bvh');
    expect(bvh.name).toMatch(/\.bvh$/);
    const parsed = new BVHLoader().parse(bvh.bytes.toString('utf8'));
    expect(parsed.skeleton.bones.map((b) => b.name)).toEqual(expect.arrayContaining([...JOINT_NAMES]));
    // 30 fps over the take.
    expect(parsed.clip.duration).toBeCloseTo(Math.floor((take?.duration ?? 0) * 30) / 30, 2);
    expect(errors).toEqual([]);
  });
});
