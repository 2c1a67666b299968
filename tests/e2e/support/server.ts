import { resolve } from 'node:path';
import type { Browser, Page } from 'playwright-core';
import { createServer, type ViteDevServer } from 'vite';
import { afterAll, beforeAll } from 'vitest';
import { launchChromium } from './browser.js';

/** The same dev server `npm start` runs, on a free port. */
export async function startDemoServer(): Promise<{ server: ViteDevServer; url: string }> {
  const server = await createServer({
    configFile: resolve(import.meta.dirname, '../../../vite.config.ts'),
    server: { port: 0, host: '127.0.0.1' },
    logLevel: 'error',
  });
  await server.listen();
  const address = server.httpServer?.address();
  if (!address || typeof address === 'string') throw new Error('demo server did not bind a port');
  return { server, url: `http://127.0.0.1:${address.port}/` };
}

/**
 * In the calling describe: starts the dev server and Chromium before its tests, runs `opened` with both
 * (the tests' own set-up: pages to open), and closes both after them.
 */
export function useDevServer(opened: (browser: Browser, url: string) => Promise<void>): void {
  let browser: Browser | undefined;
  let server: ViteDevServer | undefined;
  beforeAll(async () => {
    let url: string;
    ({ server, url } = await startDemoServer());
    browser = await launchChromium();
    await opened(browser, url);
  });
  afterAll(async () => {
    await browser?.close();
    await server?.close();
  });
}

/**
 * In the calling describe: starts the dev server and Chromium and opens one blank-state page on the
 * demo's origin before its tests (`opened` gets the page, the URL and the page errors seen), and closes
 * both after them.
 */
export function useDevServerPage(opened: (state: { page: Page; url: string; errors: string[] }) => void): void {
  useDevServer(async (browser, url) => {
    const page = await browser.newPage();
    const errors: string[] = [];
    page.on('pageerror', (err) => errors.push(err.message));
    await page.goto(url, { waitUntil: 'load' });
    opened({ page, url, errors });
  });
}
