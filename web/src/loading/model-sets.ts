// The model sets that ship in the package, by the names create({ model }) and the Vite plugin take.
// Each but the default lives in a subfolder of the models folder, with a manifest of its own.

export const MODEL_SETS = ['default', 'commercial', 'temporal', 'commercial-temporal'] as const;

/**
 * `'default'`: every training source (non-commercial use only, see the model card); `'commercial'`:
 * trained without the CC BY-NC data, for commercial use; `'temporal'`: the default data, conditioned on
 * the last second of the solve() stream; `'commercial-temporal'`: the commercial-use data, temporal.
 */
export type ModelSet = (typeof MODEL_SETS)[number];

/** Folder of each model set, relative to the models folder ('' or ending in '/'). */
export const MODEL_FOLDERS: Readonly<Record<ModelSet, string>> = {
  default: '',
  commercial: 'commercial/',
  temporal: 'temporal/',
  'commercial-temporal': 'commercial-temporal/',
};

export function isModelSet(name: unknown): name is ModelSet {
  return typeof name === 'string' && (MODEL_SETS as readonly string[]).includes(name);
}

/** The names, quoted, for an error message: `'default', 'commercial', ... or 'commercial-temporal'`. */
export function modelSetList(): string {
  const q = MODEL_SETS.map((s) => `'${s}'`);
  return `${q.slice(0, -1).join(', ')} or ${q[q.length - 1]}`;
}
