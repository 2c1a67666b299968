import type { Browser } from 'playwright-core';
import type { ViteDevServer } from 'vite';
import { afterAll, beforeAll, describe, expect, it } from 'vitest';
import { launchChromium } from './support/browser.js';
import { openDemo, settled } from './support/demo.js';
import { startDemoServer } from './support/server.js';

describe('demo page', () => {
  let browser: Browser;
  let server: ViteDevServer;
  let url: string;

  beforeAll(async () => {
    ({ server, url } = await startDemoServer());
    browser = await launchChromium();
  });

  afterAll(async () => {
    await browser?.close();
    await server?.close();
  });

  it('loads cross-origin isolated with no console errors', async () => {
    const page = await browser.newPage();
    const errors: string[] = [];
    page.on('console', (msg) => {
      if (msg.type() === 'error') errors.push(msg.text());
    });
    page.on('pageerror', (err) => errors.push(err.message));
    const response = await page.goto(url, { waitUntil: 'load' });
    expect(response?.status()).toBe(200);
    expect(response?.headers()['cross-origin-embedder-policy']).toBe('require-corp');
    await page.waitForFunction(() => document.body.dataset.ready === 'true', undefined, { timeout: 60_000 });
    expect(await page.evaluate(() => globalThis.crossOriginIsolated)).toBe(true);
    expect(await page.locator('canvas').count()).toBeGreaterThan(0);
    expect(errors).toEqual([]);
    await page.close();
  });

  it('?model=temporal runs the temporal set: its weights, a solved body, a new pose solved again', async () => {
    const { page, errors } = await openDemo(browser, url, '?model=temporal');
    const first = await settled(page);
    expect(first.modelVersion).toMatch(/^flag-1-temporal-/);
    expect(first.joints?.every(Number.isFinite)).toBe(true);
    await page.evaluate(() => window.__flagDemo?.preset('wave'));
    const second = await settled(page);
    expect(second.solveCount).toBeGreaterThan(first.solveCount);
    expect(second.joints?.every(Number.isFinite)).toBe(true);
    expect(second.joints).not.toEqual(first.joints);
    expect(errors).toEqual([]);
    await page.close();
  });

  it('an unknown ?model= says so on the page', async () => {
    const page = await browser.newPage();
    await page.goto(`${url}?model=research`, { waitUntil: 'load' });
    await page.waitForFunction(() => document.getElementById('hud-status')?.textContent?.includes('failed to load'), undefined, { timeout: 30_000 });
    expect(await page.locator('#hud-status').textContent()).toContain('?model=research: expected default, commercial or temporal');
    await page.close();
  });
});
