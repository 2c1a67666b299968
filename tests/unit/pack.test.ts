// The published package works on its own: pack a clean copy of the repository (as a fresh clone has
// it: no dist/, so `prepack` must build), lint the tarball as the registry's tools do (publint,
// arethetypeswrong), install it into an empty project (offline, from the npm cache), then run the quick
// start of docs/api.md there with plain Node, using the models shipped inside the package.
import { execFileSync, spawnSync } from 'node:child_process';
import { copyFileSync, existsSync, lstatSync, mkdirSync, mkdtempSync, readFileSync, readdirSync, rmSync, symlinkSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { afterAll, describe, expect, it } from 'vitest';

const repo = resolve(import.meta.dirname, '../..');
const npm = process.platform === 'win32' ? 'npm.cmd' : 'npm';
const work = mkdtempSync(join(tmpdir(), 'flag-pack-'));
const bin = (name: string): string => resolve(repo, 'node_modules/.bin', name);

/** The block after `<!-- snippet:quickstart -->` in a doc, verbatim. */
function quickstart(doc: string): string {
  const m = /<!-- snippet:quickstart -->\s*```js\n([\s\S]*?)```/.exec(readFileSync(resolve(repo, doc), 'utf8'));
  if (!m) throw new Error(`${doc} has no quickstart snippet`);
  return m[1];
}

function run(cmd: string, args: string[], cwd: string): string {
  const r = spawnSync(cmd, args, { cwd, encoding: 'utf8', timeout: 300_000 });
  if (r.status !== 0) throw new Error(`${cmd} ${args.join(' ')} failed (${r.status}):\n${r.stdout}\n${r.stderr}`);
  return r.stdout;
}

/** The repository's files as a clone has them (tracked, plus new ones not ignored), node_modules linked. */
function cleanCopy(into: string): void {
  const listed = execFileSync('git', ['ls-files', '-z', '--cached', '--others', '--exclude-standard'], { cwd: repo }).toString('utf8');
  for (const file of listed.split('\0').filter((f) => f && existsSync(join(repo, f)) && lstatSync(join(repo, f)).isFile())) {
    mkdirSync(dirname(join(into, file)), { recursive: true });
    copyFileSync(join(repo, file), join(into, file));
  }
  symlinkSync(join(repo, 'node_modules'), join(into, 'node_modules'), 'dir');
}

describe('npm package', () => {
  afterAll(() => rmSync(work, { recursive: true, force: true }));

  it('packs a clean tree with its models, passes publint and attw, installs offline and runs the docs quick start', () => {
    const clone = join(work, 'clone');
    cleanCopy(clone);
    expect(existsSync(join(clone, 'dist'))).toBe(false);
    const packed = JSON.parse(run(npm, ['pack', '--json', '--pack-destination', work], clone)) as { filename: string; files: { path: string }[] }[];
    const files = packed[0].files.map((f) => f.path);
    const tarball = join(work, packed[0].filename);
    // Exports, types per entry, ESM, side effects: errors and warnings both fail.
    run(bin('publint'), ['run', tarball, '--strict'], work);
    // An ESM-only package: node10 and require() resolution are out of scope, everything else must resolve with types.
    run(bin('attw'), [tarball, '--profile', 'esm-only', '--format', 'ascii'], work);
    // Every file each model set's manifest lists, the commercial set's body through its body_base ('../').
    const listedIn = (dir: string): string[] => {
      const m = JSON.parse(readFileSync(join(clone, dir, 'manifest.json'), 'utf8')) as { files: { name: string }[]; body_base?: string };
      const up = (m.body_base ?? '').split('../').length - 1;
      const bodyDir = dir.split('/').slice(0, dir.split('/').length - up).join('/');
      return [`${dir}/manifest.json`, ...m.files.map((f) => `${f.name.endsWith('.bin') ? bodyDir : dir}/${f.name}`)];
    };
    const listed = [...listedIn('dist/models'), ...listedIn('dist/models/commercial')];
    // Every asset the manifest lists ships, so body: 'full' works from npm too.
    for (const f of ['dist/index.js', 'dist/index.d.ts', 'dist/vite.js', 'dist/vite/index.d.ts', 'dist/models/manifest.json', ...listed]) {
      expect(files).toContain(f);
    }
    const worker = files.find((f) => /^dist\/assets\/worker-[\w-]+\.js$/.test(f));
    expect(worker).toBeDefined();
    // The plain pattern an app's bundler turns into a worker chunk.
    const bundle = readFileSync(join(clone, 'dist/index.js'), 'utf8');
    expect(bundle).toContain(`new Worker(new URL("./${worker!.slice('dist/'.length)}", import.meta.url)`);
    expect(files.some((f) => f.startsWith('web/') || f.startsWith('tests/') || f.startsWith('export/'))).toBe(false);

    const project = join(work, 'app');
    execFileSync('mkdir', ['-p', project]);
    // Pin @types/node (a transitive dependency of onnxruntime-web's protobufjs) to the version this
    // repository installed, so every package resolves from the local npm cache.
    const typesNode = (JSON.parse(readFileSync(resolve(repo, 'node_modules/@types/node/package.json'), 'utf8')) as { version: string }).version;
    writeFileSync(join(project, 'package.json'), JSON.stringify({ name: 'app', private: true, type: 'module', overrides: { '@types/node': typesNode } }));
    const install = ['install', '--no-audit', '--no-fund', '--ignore-scripts', tarball];
    const offline = spawnSync(npm, [...install, '--offline'], { cwd: project, encoding: 'utf8', timeout: 120_000 });
    // Only when something is missing from the cache: the npm registry is the one network source allowed.
    if (offline.status !== 0) run(npm, [...install, '--prefer-offline'], project);
    expect(readdirSync(join(project, 'node_modules'))).toEqual(expect.arrayContaining(['flag-avatar', 'onnxruntime-web']));

    // README.md shows the same snippet, so running one runs both.
    expect(quickstart('README.md')).toBe(quickstart('docs/api.md'));
    writeFileSync(join(project, 'quickstart.mjs'), quickstart('docs/api.md'));
    const out = run(process.execPath, ['quickstart.mjs'], project);
    const line = (label: string) => {
      const l = out.split('\n').find((s) => s.startsWith(label));
      if (!l) throw new Error(`no "${label}" in output:\n${out}`);
      return l.slice(label.length).trim();
    };
    expect(line('head joint').split(' ').map(Number)).toEqual([0, 1.65, 0]);
    const pelvis = line('pelvis').split(' ').map(Number);
    expect(pelvis.every(Number.isFinite)).toBe(true);
    expect(pelvis[1]).toBeLessThan(1.65);
    const spread = Number(line('largest joint spread (m)'));
    expect(spread).toBeGreaterThan(0);
    expect(spread).toBeLessThan(5);
    expect(line('out of distribution')).toMatch(/^(true|false)$/);

    // Class names survive the build: Node prints `FlagInputError [...]`, not a minified name.
    writeFileSync(
      join(project, 'names.mjs'),
      "import { inspect } from 'node:util';\nimport { FlagAvatar } from 'flag-avatar';\n" +
        "try { await FlagAvatar.create({ model: 'nope' }); } catch (e) { console.log(e.constructor.name, e.name, inspect(e).split('\\n')[0]); }\n",
    );
    expect(run(process.execPath, ['names.mjs'], project).trim()).toBe("FlagInputError FlagInputError FlagInputError: options.model: expected 'default', 'commercial', 'temporal' or 'commercial-temporal', got the string \"nope\"");

    writeFileSync(
      join(project, 'full.mjs'),
      "import { FlagAvatar } from 'flag-avatar';\nconst a = await FlagAvatar.create({ body: 'full', warmup: 0 });\nconsole.log(a.body.kind, a.body.numVertices);\nawait a.dispose();\n",
    );
    const [kind, vertices] = run(process.execPath, ['full.mjs'], project).trim().split(' ');
    expect(kind).toBe('full');
    expect(Number(vertices)).toBeGreaterThan(1000);
  }, 300_000);
});
