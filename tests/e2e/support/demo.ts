// Helpers for the demo page tests: open it, wait for it, read its canvas pixels.
import type { Browser, Page } from 'playwright-core';
import type { DemoSnapshot, FlagDemoApi } from '../../../web/demo/hooks.js';
import { useDevServer } from './server.js';

export type { DemoSnapshot };

export interface OpenedDemo {
  page: Page;
  /** Console errors and uncaught page errors seen so far. */
  errors: string[];
  /** Every URL the page (and its workers) requested. */
  requests: string[];
}

/** Opens the demo (optionally with a query such as '?iwer') and waits until it is interactive. */
export async function openDemo(browser: Browser, url: string, query = '', viewport = { width: 960, height: 640 }): Promise<OpenedDemo> {
  const page = await browser.newPage({ viewport });
  const errors: string[] = [];
  page.on('console', (msg) => {
    if (msg.type() === 'error') errors.push(msg.text());
  });
  page.on('pageerror', (err) => errors.push(err.message));
  const requests: string[] = [];
  page.context().on('request', (req) => requests.push(req.url()));
  await page.goto(url + query, { waitUntil: 'load' });
  await page.waitForFunction(() => document.body.dataset.ready === 'true', undefined, { timeout: 90_000 });
  return { page, errors, requests };
}

/**
 * In the calling describe: starts the dev server and Chromium and opens the demo at `query` before its
 * tests (`opened` gets the page and the server's URL), and closes both after them.
 */
export function useDemoPage(query: string, opened: (demo: OpenedDemo & { url: string }) => void): void {
  useDevServer(async (browser, url) => opened({ ...(await openDemo(browser, url, query)), url }));
}

export function snapshot(page: Page): Promise<DemoSnapshot> {
  return page.evaluate(() => (window.__flagDemo as FlagDemoApi).snapshot());
}

/** Waits until the body on screen was solved from the current input (and drawn). */
export function settled(page: Page, timeoutMs = 60_000): Promise<DemoSnapshot> {
  return page.evaluate((t) => (window.__flagDemo as FlagDemoApi).settled(t), timeoutMs);
}

export interface Region {
  x: number;
  y: number;
  width: number;
  height: number;
}

/** RGBA pixels of a CSS-pixel region of the WebGL canvas, read after two more frames were drawn. */
export async function canvasPixels(page: Page, region: Region): Promise<{ width: number; height: number; data: Uint8Array }> {
  const out = await page.evaluate(async (r) => {
    await new Promise<void>((done) => requestAnimationFrame(() => requestAnimationFrame(() => done())));
    const src = document.querySelector<HTMLCanvasElement>('#app canvas');
    if (!src) throw new Error('no canvas');
    const scale = src.width / src.clientWidth;
    const bounds = src.getBoundingClientRect();
    const sx = Math.max(0, Math.round((r.x - bounds.left) * scale));
    const sy = Math.max(0, Math.round((r.y - bounds.top) * scale));
    const w = Math.max(1, Math.min(src.width - sx, Math.round(r.width * scale)));
    const h = Math.max(1, Math.min(src.height - sy, Math.round(r.height * scale)));
    const c = document.createElement('canvas');
    c.width = w;
    c.height = h;
    const ctx = c.getContext('2d');
    if (!ctx) throw new Error('no 2d context');
    ctx.drawImage(src, sx, sy, w, h, 0, 0, w, h);
    const data = ctx.getImageData(0, 0, w, h).data;
    let bin = '';
    for (let i = 0; i < data.length; i++) bin += String.fromCharCode(data[i]);
    return { width: w, height: h, b64: btoa(bin) };
  }, region);
  return { width: out.width, height: out.height, data: new Uint8Array(Buffer.from(out.b64, 'base64')) };
}

/** Fraction of pixels whose RGB differs by more than `tolerance` (0-255) in any channel. */
export function differingFraction(a: Uint8Array, b: Uint8Array, tolerance = 24): number {
  if (a.length !== b.length) throw new Error(`pixel buffers differ in size: ${a.length} vs ${b.length}`);
  let n = 0;
  for (let i = 0; i < a.length; i += 4) {
    if (Math.abs(a[i] - b[i]) > tolerance || Math.abs(a[i + 1] - b[i + 1]) > tolerance || Math.abs(a[i + 2] - b[i + 2]) > tolerance) n++;
  }
  return n / (a.length / 4);
}

/** Mean RGB of the pixels that differ from the background pixels `bg` (i.e. the body's own pixels). */
export function meanColorWhere(pixels: Uint8Array, bg: Uint8Array, tolerance = 24): [number, number, number] {
  let r = 0, g = 0, b = 0, n = 0;
  for (let i = 0; i < pixels.length; i += 4) {
    const differs =
      Math.abs(pixels[i] - bg[i]) > tolerance || Math.abs(pixels[i + 1] - bg[i + 1]) > tolerance || Math.abs(pixels[i + 2] - bg[i + 2]) > tolerance;
    if (!differs) continue;
    r += pixels[i];
    g += pixels[i + 1];
    b += pixels[i + 2];
    n++;
  }
  return n ? [r / n, g / n, b / n] : [0, 0, 0];
}

/**
 * How far the solved head joint is from the head tracker lowered by the frame's crouch: planted feet
 * lower the whole body where the legs cannot reach the floor (0 with planting off).
 */
export function headOffTracker(s: DemoSnapshot): number {
  const [x, y, z] = s.targets.head.position;
  return dist3(s.joints ?? [], 15 * 3, [x, y - (s.feet?.crouch ?? 0), z]);
}

export function dist3(a: ArrayLike<number>, ao: number, b: ArrayLike<number>, bo = 0): number {
  return Math.hypot(a[ao] - b[bo], a[ao + 1] - b[bo + 1], a[ao + 2] - b[bo + 2]);
}
