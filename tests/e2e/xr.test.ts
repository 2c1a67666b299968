// The WebXR path under the IWER emulated Quest 3 (`?iwer`): Enter VR, then scripted headset and
// controller / hand-tracking poses drive the solver, the wrists follow, squeeze calibrates the height (and
// the arm span in a T-pose).
import type { XRDevice } from 'iwer';
import type { Page } from 'playwright-core';
import { describe, expect, it } from 'vitest';
import { dist3, headOffTracker, settled, snapshot, useDemoPage } from './support/demo.js';

const LEFT_WRIST = 20 * 3;
const RIGHT_WRIST = 21 * 3;

type Side = 'left' | 'right';

/** Moves an emulated device in the page; `which` is 'head', a controller or a tracked hand. */
async function place(page: Page, which: 'head' | `controller-${Side}` | `hand-${Side}`, position: [number, number, number]): Promise<void> {
  await page.evaluate(
    ([w, p]) => {
      const device = window.__flagDemo?.emulator as XRDevice | null;
      if (!device) throw new Error('no emulated device: the page was not opened with ?iwer');
      const target =
        w === 'head'
          ? device
          : w.startsWith('controller-')
            ? device.controllers[w.slice(11) as 'left' | 'right']
            : device.hands[w.slice(5) as 'left' | 'right'];
      if (!target) throw new Error(`emulated device has no ${w}`);
      target.position.set(p[0], p[1], p[2]);
    },
    [which, position] as const,
  );
}

describe('demo page (WebXR, IWER emulated Quest 3)', () => {
  let page: Page;
  let errors: string[];
  useDemoPage('?iwer', (demo) => ({ page, errors } = demo));

  it('offers Enter VR and Enter AR, and the VR button starts an immersive session in first person', async () => {
    const s = await snapshot(page);
    expect(s.xr.supported['immersive-vr']).toBe(true);
    expect(s.xr.supported['immersive-ar']).toBe(true);
    expect(await page.isVisible('#enter-vr')).toBe(true);
    expect(await page.isVisible('#enter-ar')).toBe(true);
    await page.click('#enter-vr');
    await page.waitForFunction(() => window.__flagDemo?.snapshot().xr.presenting === true, undefined, { timeout: 30_000 });
    const x = await settled(page);
    expect(x.xr.mode).toBe('immersive-vr');
    // Own body without the head from first person, plus the mirror copy; the desktop body is hidden.
    expect(x.visible).toEqual({ desktop: false, firstPerson: true, mirror: true });
    // Controllers are the hand source; the headset drives the head joint.
    expect(x.xr.hands).toEqual({ left: 'grip', right: 'grip' });
    expect(headOffTracker(x)).toBeLessThan(0.02);
  });

  it('scripted controller motion moves the solved wrists with the controllers', async () => {
    await place(page, 'controller-right', [0.25, 1.1, -0.3]);
    await place(page, 'controller-left', [-0.25, 1.1, -0.3]);
    const a = await settled(page);
    await place(page, 'controller-right', [0.45, 1.45, -0.35]);
    await place(page, 'controller-left', [-0.3, 0.95, -0.2]);
    const b = await settled(page);
    // The page read the new grip poses (wrist = grip + fixed offset, so the target moves by the same amount) ...
    expect(dist3(b.targets.rightHand.position, 0, a.targets.rightHand.position)).toBeGreaterThan(0.3);
    // ... and the drawn wrists sit on them and moved by about as much.
    expect(dist3(b.joints ?? [], RIGHT_WRIST, b.targets.rightHand.position)).toBeLessThan(0.02);
    expect(dist3(b.joints ?? [], LEFT_WRIST, b.targets.leftHand.position)).toBeLessThan(0.02);
    const moved = dist3(b.joints ?? [], RIGHT_WRIST, a.joints ?? [], RIGHT_WRIST);
    expect(moved).toBeGreaterThan(0.3);
    expect(b.solvedInput?.rightHand?.position).toEqual(b.targets.rightHand.position);
  });

  it('moving the headset moves the head joint; squeezing a controller calibrates the height', async () => {
    const before = await settled(page);
    await place(page, 'head', [0.1, 1.45, 0.05]);
    const moved = await settled(page);
    // The head joint is the viewer moved by the default viewer offset: 4.1 cm down, 8.1 cm back.
    const [hx, hy, hz] = moved.targets.head.position;
    expect(hy).toBeCloseTo(1.45 - 0.0411, 3);
    expect(Math.hypot(hx - 0.1, hz - 0.05)).toBeCloseTo(0.0812, 3);
    expect(headOffTracker(moved)).toBeLessThan(0.02);
    await page.evaluate(() => {
      const device = window.__flagDemo?.emulator as XRDevice;
      device.controllers.left?.updateButtonValue('squeeze', 1);
    });
    await page.waitForFunction((h) => (window.__flagDemo?.snapshot().settings.height ?? h) < h - 0.05, before.settings.height, { timeout: 20_000 });
    const calibrated = await settled(page);
    // A 1.41 m head joint belongs to a shorter person than the default 1.72 m.
    expect(calibrated.settings.height).toBeLessThan(1.65);
    expect(calibrated.betas[0]).toBeLessThan(before.betas[0]);
    await page.evaluate(() => (window.__flagDemo?.emulator as XRDevice).controllers.left?.updateButtonValue('squeeze', 0));
    await place(page, 'head', [0, 1.6, 0]);
  });

  it('squeezing in a T-pose calibrates the arm span as well: longer arms than the height alone gives', async () => {
    await place(page, 'head', [0, 1.62, 0]);
    await place(page, 'controller-left', [-0.74, 1.4, 0]);
    await place(page, 'controller-right', [0.74, 1.4, 0]);
    const before = await settled(page);
    expect(before.settings.shape[0]).toBe(0);
    await page.evaluate(() => (window.__flagDemo?.emulator as XRDevice).controllers.right?.updateButtonValue('squeeze', 1));
    await page.waitForFunction(() => (window.__flagDemo?.snapshot().settings.shape[0] ?? 0) !== 0, undefined, { timeout: 20_000 });
    const calibrated = await settled(page);
    expect(await page.textContent('#hud-status')).toMatch(/arm span 1\.[45]\d m/);
    // A 1.48 m span at this height is long for the mean body's proportions (1.33 m at 1.70 m): the betas that
    // lengthen the arms (betas[1] < 0 on the shipped body) move.
    expect(calibrated.settings.shape[0]).toBeLessThan(-0.5);
    expect(calibrated.betas[1]).toBeCloseTo(calibrated.settings.shape[0], 5);
    expect(calibrated.settings.height).toBeGreaterThan(1.6);
    expect(calibrated.settings.height).toBeLessThan(1.9);
    await page.evaluate(() => (window.__flagDemo?.emulator as XRDevice).controllers.right?.updateButtonValue('squeeze', 0));
  });

  it('hand tracking is preferred when present: the wrist joints feed the solver', async () => {
    await page.evaluate(() => {
      (window.__flagDemo?.emulator as XRDevice).primaryInputMode = 'hand';
    });
    await page.waitForFunction(() => window.__flagDemo?.snapshot().xr.hands.right === 'wrist', undefined, { timeout: 20_000 });
    await place(page, 'hand-right', [0.3, 1.3, -0.3]);
    const a = await settled(page);
    await place(page, 'hand-right', [0.15, 1.5, -0.3]); // within the reach of the calibrated (shorter) body
    const b = await settled(page);
    expect(b.xr.hands).toEqual({ left: 'wrist', right: 'wrist' });
    expect(dist3(b.targets.rightHand.position, 0, a.targets.rightHand.position)).toBeGreaterThan(0.25);
    expect(dist3(b.joints ?? [], RIGHT_WRIST, b.targets.rightHand.position)).toBeLessThan(0.02);
  });

  it('ending the session returns to the desktop view; Enter AR starts a passthrough session', async () => {
    await page.evaluate(() => window.__flagDemo?.exitXR());
    await page.waitForFunction(() => window.__flagDemo?.snapshot().xr.presenting === false, undefined, { timeout: 20_000 });
    const s = await settled(page);
    expect(s.visible).toEqual({ desktop: true, firstPerson: false, mirror: false });
    expect(s.xr.hands).toEqual({ left: 'none', right: 'none' });

    await page.click('#enter-ar');
    await page.waitForFunction(() => window.__flagDemo?.snapshot().xr.mode === 'immersive-ar', undefined, { timeout: 20_000 });
    const ar = await settled(page);
    expect(ar.visible.firstPerson).toBe(true);
    expect(headOffTracker(ar)).toBeLessThan(0.02);
    await page.evaluate(() => window.__flagDemo?.exitXR());
    await page.waitForFunction(() => window.__flagDemo?.snapshot().xr.presenting === false, undefined, { timeout: 20_000 });
    expect(errors).toEqual([]);
  });
});
