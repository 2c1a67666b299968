// The library's modules form a graph without cycles, and its folders are layers (docs/layout.md): a
// folder imports from the rows below its own, never from above. Type-only imports count too: a cycle or
// an upward edge through types still ties two layers together, and the next edit that needs a value
// along it makes it a runtime one.
import { existsSync, readdirSync, readFileSync, statSync } from 'node:fs';
import { dirname, join, relative, resolve } from 'node:path';
import { describe, expect, it } from 'vitest';

const repo = resolve(import.meta.dirname, '../..');
const src = join(repo, 'web/src');

function sources(dir: string): string[] {
  return readdirSync(dir, { withFileTypes: true }).flatMap((e) => {
    const p = join(dir, e.name);
    if (e.isDirectory()) return sources(p);
    return e.name.endsWith('.ts') && !e.name.endsWith('.d.ts') ? [p] : [];
  });
}

// Static `import ... from`, `export ... from`, side-effect `import '...'` and dynamic `import('...')`
// with a literal relative specifier; `new URL('...', import.meta.url)` (the worker) is a module too.
const SPECIFIERS = [
  /\b(?:import|export)\s+(?:type\s+)?[^'";]*?\bfrom\s*['"](\.{1,2}\/[^'"]+)['"]/g,
  /\bimport\s*['"](\.{1,2}\/[^'"]+)['"]/g,
  /\bimport\s*\(\s*['"](\.{1,2}\/[^'"]+)['"]\s*\)/g,
  /\bnew\s+URL\(\s*['"](\.{1,2}\/[^'"]+\.ts)['"]\s*,\s*import\.meta\.url/g,
];

/** The file a relative specifier names: `.js` written for its `.ts`, or a folder's `index.ts`. */
function resolveSpecifier(from: string, spec: string): string | null {
  const base = resolve(dirname(from), spec);
  const candidates = [base.replace(/\.js$/, '.ts'), base, `${base}.ts`, join(base, 'index.ts')];
  return candidates.find((c) => c.endsWith('.ts') && existsSync(c) && statSync(c).isFile()) ?? null;
}

function importGraph(): { graph: Map<string, string[]>; unresolved: string[] } {
  const graph = new Map<string, string[]>();
  const unresolved: string[] = [];
  for (const file of sources(src)) {
    // Comments may quote imports; they are not edges.
    const text = readFileSync(file, 'utf8').replace(/\/\*[\s\S]*?\*\//g, '').replace(/^\s*\/\/.*$/gm, '');
    const deps = new Set<string>();
    for (const re of SPECIFIERS) {
      for (const m of text.matchAll(re)) {
        const target = resolveSpecifier(file, m[1]);
        if (target === null) unresolved.push(`${relative(repo, file)}: ${m[1]}`);
        else deps.add(target);
      }
    }
    graph.set(file, [...deps].sort());
  }
  return { graph, unresolved };
}

/** Every cycle found by a depth-first search, each as the files around it (first file repeated last). */
function findCycles(graph: Map<string, string[]>): string[][] {
  const state = new Map<string, 'open' | 'done'>();
  const stack: string[] = [];
  const cycles: string[][] = [];
  const visit = (f: string): void => {
    state.set(f, 'open');
    stack.push(f);
    for (const d of graph.get(f) ?? []) {
      const s = state.get(d);
      if (s === 'open') cycles.push([...stack.slice(stack.indexOf(d)), d]);
      else if (s === undefined) visit(d);
    }
    stack.pop();
    state.set(f, 'done');
  };
  for (const f of [...graph.keys()].sort()) if (!state.has(f)) visit(f);
  return cycles;
}

// docs/layout.md's table, bottom row first.
const LAYERS: readonly (readonly string[])[] = [
  ['math', 'errors'],
  ['body', 'input', 'onnx'],
  ['devices', 'recording', 'temporal', 'fit', 'ik', 'smoothing', 'net'],
  ['feet'],
  ['loading', 'runtime'],
  ['worker'],
  ['avatar'],
  ['room'],
  ['retarget', 'character', 'animation', 'vrm'],
];
// Within the top row the characters build on the retargeter, and clips on the characters.
const SAME_ROW: ReadonlySet<string> = new Set(['character>retarget', 'vrm>retarget', 'animation>retarget', 'animation>character']);
// The Vite plugin runs in the app's build (Node), not in the page: it stands alone but for the model
// sets' names, which it shares with create({ model }).
const STANDALONE: ReadonlySet<string> = new Set(['vite']);
const VITE_SHARES: ReadonlySet<string> = new Set(['loading/model-sets.ts']);

/** The folder of a module under web/src; null for the package entries at its root. */
function folderOf(file: string): string | null {
  const parts = relative(src, file).split('/');
  return parts.length > 1 ? parts[0] : null;
}

describe('web/src layout', () => {
  const { graph, unresolved } = importGraph();

  it('reads every module and resolves every relative import', () => {
    expect(graph.size).toBeGreaterThan(50);
    expect(graph.get(join(src, 'index.ts'))?.length).toBeGreaterThan(5);
    expect(unresolved).toEqual([]);
  });

  it('has no import cycle', () => {
    const cycles = findCycles(graph).map((c) => c.map((f) => relative(src, f)).join(' -> '));
    expect(cycles, `import cycles in web/src:\n${cycles.join('\n')}`).toEqual([]);
  });

  it('the cycle check finds a cycle where there is one', () => {
    const g = new Map([['a', ['b']], ['b', ['c']], ['c', ['a']], ['d', ['a']]]);
    expect(findCycles(g)).toEqual([['a', 'b', 'c', 'a']]);
  });

  it('every folder sits in a layer', () => {
    const folders = readdirSync(src, { withFileTypes: true }).filter((e) => e.isDirectory()).map((e) => e.name);
    const placed = new Set([...LAYERS.flat(), ...STANDALONE]);
    expect(folders.filter((f) => !placed.has(f))).toEqual([]);
  });

  it('imports only from the layers below, never from above', () => {
    const row = new Map(LAYERS.flatMap((names, i) => names.map((n) => [n, i] as const)));
    const wrong: string[] = [];
    for (const [file, deps] of graph) {
      const from = folderOf(file);
      if (from === null) continue;
      for (const dep of deps) {
        const to = folderOf(dep);
        if (to === from) continue;
        if (from === 'vite' && VITE_SHARES.has(relative(src, dep))) continue;
        const ok = to !== null && !STANDALONE.has(from) && !STANDALONE.has(to) && (row.get(to)! < row.get(from)! || SAME_ROW.has(`${from}>${to}`));
        if (!ok) wrong.push(`${relative(src, file)} -> ${relative(src, dep)}`);
      }
    }
    expect(wrong, `imports against the layers of docs/layout.md:\n${wrong.join('\n')}`).toEqual([]);
  });

  it('only the top row imports three.js and three-vrm, so the core entry never pulls them in', () => {
    const top = new Set(LAYERS[LAYERS.length - 1]);
    const wrong = sources(src).filter((f) => {
      const folder = folderOf(f);
      return folder !== null && !top.has(folder) && /\bfrom\s*['"](?:three|@pixiv\/)/.test(readFileSync(f, 'utf8'));
    });
    expect(wrong.map((f) => relative(src, f))).toEqual([]);
  });

  it('keeps the root to the package entries; everything else lives in a folder of its own', () => {
    const root = readdirSync(src).filter((n) => n.endsWith('.ts'));
    expect(root.sort()).toEqual(['index.ts', 'net.ts', 'three.ts', 'vrm.ts']);
  });
});
