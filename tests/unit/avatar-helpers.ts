// Shared by the library's unit tests: the shipped models read from public/models.
import { readFileSync } from 'node:fs';
import { resolve } from 'node:path';
import { pathToFileURL } from 'node:url';
import { expect } from 'vitest';
import { FlagAvatar, type SolvedPose, type SolveResult, type TrackingInput } from '../../web/src/index.js';
import { parseManifest } from '../../web/src/loading/manifest.js';
import { FlagModels, type ModelBytes, type ModelUrls, type RuntimeOptions } from '../../web/src/runtime/flag-models.js';

export const modelsDir = resolve(import.meta.dirname, '../../public/models');
export const modelBaseUrl = pathToFileURL(`${modelsDir}/`);

/** The temporal model set: public/models/temporal/. */
export const temporalModelBaseUrl = new URL('temporal/', modelBaseUrl);

const FILES: ModelUrls = { lra: 'lra.onnx', generate: 'flow_generate.onnx', normalize: 'flow_normalize.onnx' };

/** The sessions of a shipped set, opened as create() opens them ('' the default set, 'temporal/' the temporal one). */
export async function loadShippedModels(set: '' | 'temporal/' | 'commercial/' = '', options: RuntimeOptions = { numThreads: 1 }): Promise<FlagModels> {
  const dir = resolve(modelsDir, set);
  const base = new URL(set, modelBaseUrl);
  const manifest = parseManifest(JSON.parse(readFileSync(resolve(dir, 'manifest.json'), 'utf8')), new URL('manifest.json', base).href);
  const files: ModelUrls = manifest.temporal ? { ...FILES, temporal: 'temporal.onnx' } : FILES;
  const bytes = Object.fromEntries(
    Object.entries(files).map(([k, f]) => [k, new Uint8Array(readFileSync(resolve(dir, f)))]),
  ) as unknown as ModelBytes;
  const urls = Object.fromEntries(Object.entries(files).map(([k, f]) => [k, new URL(f, base).href])) as unknown as ModelUrls;
  return FlagModels.create(bytes, urls, options, manifest.temporal);
}

// A person at (0.3, 0, -0.5) in a WebXR 'local-floor' space, looking down -Z, hands in front.
export const standing: TrackingInput = {
  head: { position: [0.3, 1.62, -0.5], quaternion: [0, 0, 0, 1] },
  leftHand: { position: [0.05, 1.1, -0.8], quaternion: [0, 0, 0, 1] },
  rightHand: { position: [0.55, 1.1, -0.8], quaternion: [0, 0, 0, 1] },
};

export function ok(r: SolveResult): SolvedPose {
  if (r.status !== 'ok') throw new Error(`expected a pose, got ${r.status}`);
  return r;
}

/** The error create() rejects with for `options` (an avatar it makes instead is disposed, and the test fails). */
export async function createRejection<E extends Error>(options: Parameters<typeof FlagAvatar.create>[0], type: abstract new (...args: never[]) => E): Promise<E> {
  const settled = await FlagAvatar.create(options).then(
    async (a) => {
      await a.dispose();
      return null;
    },
    (e: unknown) => e,
  );
  expect(settled).toBeInstanceOf(type);
  return settled as E;
}

/** The error `fn` throws, checked to be a `type` (fails the test when it throws anything else, or nothing). */
export function thrown<E extends Error>(fn: () => unknown, type: abstract new (...args: never[]) => E): E {
  try {
    fn();
  } catch (e) {
    expect(e).toBeInstanceOf(type);
    return e as E;
  }
  throw new Error(`expected a ${type.name}`);
}
