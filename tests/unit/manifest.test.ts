import { createHash } from 'node:crypto';
import { copyFileSync, mkdtempSync, readFileSync, readdirSync, rmSync, unlinkSync, writeFileSync } from 'node:fs';
import { createServer, type Server } from 'node:http';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { pathToFileURL } from 'node:url';
import { afterAll, beforeAll, describe, expect, it } from 'vitest';
import { type CreateOptions, FlagAvatar, FlagLoadError } from '../../web/src/index.js';
import { parseManifest } from '../../web/src/loading/manifest.js';
import { createRejection, modelsDir, ok, standing, thrown } from './avatar-helpers.js';

const shipped = JSON.parse(readFileSync(join(modelsDir, 'manifest.json'), 'utf8')) as Record<string, unknown>;
const URL_ = 'https://example.test/models/manifest.json';

describe('parseManifest', () => {
  it('reads the shipped manifest', () => {
    const m = parseManifest(shipped, URL_);
    expect(m.modelVersion).toMatch(/^flag-1-/);
    expect(m.files.map((f) => f.name)).toEqual(expect.arrayContaining(['lra.onnx', 'flow_generate.onnx', 'flow_normalize.onnx', 'body-web.bin']));
    expect(m.bodyBase).toBe('');
  });

  it('reads the commercial-use set, whose body is the default set\'s', () => {
    const commercial = JSON.parse(readFileSync(join(modelsDir, 'commercial', 'manifest.json'), 'utf8')) as Record<string, unknown>;
    const m = parseManifest(commercial, URL_);
    expect(m.bodyBase).toBe('../');
    expect(m.modelVersion).not.toBe(parseManifest(shipped, URL_).modelVersion);
    const body = (name: string, of: ReturnType<typeof parseManifest>) => of.files.find((f) => f.name === name);
    expect(body('body-web.bin', m)).toEqual(body('body-web.bin', parseManifest(shipped, URL_)));
  });

  it.each([
    ['format 2', { format: 2 }, /unsupported manifest format 2/],
    ['model from another family', { model_version: 'flag-2-big' }, /unsupported model version "flag-2-big"/],
    ['other opset', { opset: 18 }, /opset 18/],
    ['files not a list', { files: {} }, /files must be an array/],
    ['bad digest', { files: [{ name: 'lra.onnx', bytes: 1, sha256: 'abc' }] }, /files\[0\]\.sha256/],
    ['path in name', { files: [{ name: '../lra.onnx', bytes: 1, sha256: '0'.repeat(64) }] }, /files\[0\]\.name/],
    ['body_base leaving the package', { body_base: 'https://elsewhere.test/' }, /body_base/],
    ['body_base into a subfolder', { body_base: 'other/' }, /body_base/],
    ['body_base not a string', { body_base: 1 }, /body_base/],
  ])('rejects %s, naming the manifest URL', (_label, patch, message) => {
    const e = thrown(() => parseManifest({ ...shipped, ...patch }, URL_), FlagLoadError);
    expect(e.url).toBe(URL_);
    expect(e.message).toMatch(message);
  });

  it('rejects non-objects', () => {
    expect(thrown(() => parseManifest([], URL_), FlagLoadError).message).toMatch(/expected a JSON object/);
  });
});

/** A writable copy of the shipped model folder. */
function copyModels(): string {
  const dir = mkdtempSync(join(tmpdir(), 'flag-models-'));
  // The default set's files only (the commercial/ set is a folder of its own).
  for (const f of readdirSync(modelsDir, { withFileTypes: true })) if (f.isFile() && f.name !== 'body.bin') copyFileSync(join(modelsDir, f.name), join(dir, f.name));
  return dir;
}

function rewriteManifest(dir: string, edit: (m: Record<string, unknown>) => void): void {
  const m = JSON.parse(readFileSync(join(dir, 'manifest.json'), 'utf8')) as Record<string, unknown>;
  edit(m);
  writeFileSync(join(dir, 'manifest.json'), JSON.stringify(m));
}

/** Replaces a file and records its true size and digest, so only later checks can catch it. */
function replaceListed(dir: string, name: string, bytes: Uint8Array): void {
  writeFileSync(join(dir, name), bytes);
  rewriteManifest(dir, (m) => {
    for (const f of m.files as { name: string; bytes: number; sha256: string }[]) {
      if (f.name === name) Object.assign(f, { bytes: bytes.length, sha256: createHash('sha256').update(bytes).digest('hex') });
    }
  });
}

function createError(base: string | URL, options: CreateOptions = {}): Promise<FlagLoadError> {
  return createRejection({ ...options, modelBaseUrl: base }, FlagLoadError);
}

describe('FlagAvatar.create: missing or corrupted assets give FlagLoadError naming the URL', () => {
  const dirs: string[] = [];
  const fresh = () => {
    const d = copyModels();
    dirs.push(d);
    return d;
  };
  let server: Server;
  let httpBase = '';
  let httpDir = '';

  beforeAll(async () => {
    httpDir = fresh();
    unlinkSync(join(httpDir, 'flow_normalize.onnx'));
    server = createServer((req, res) => {
      try {
        res.end(readFileSync(join(httpDir, decodeURIComponent(new URL(req.url ?? '/', 'http://x').pathname))));
      } catch {
        res.statusCode = 404;
        res.end('not found');
      }
    });
    await new Promise<void>((r) => server.listen(0, '127.0.0.1', r));
    const addr = server.address();
    httpBase = `http://127.0.0.1:${typeof addr === 'object' && addr ? addr.port : 0}/`;
  });

  afterAll(async () => {
    await new Promise((r) => server?.close(r));
    for (const d of dirs) rmSync(d, { recursive: true, force: true });
  });

  it('HTTP 404: create() does without flow_normalize.onnx; logLikelihood() names it and how to get it', async () => {
    const avatar = await FlagAvatar.create({ modelBaseUrl: httpBase, warmup: 0 });
    try {
      const r = ok(await avatar.solve(standing));
      for (let attempt = 0; attempt < 2; attempt++) {
        const e = await avatar.logLikelihood(r.pose, standing).then(() => null, (x: unknown) => x);
        expect(e).toBeInstanceOf(FlagLoadError);
        expect((e as FlagLoadError).url).toBe(`${httpBase}flow_normalize.onnx`);
        expect((e as FlagLoadError).message).toMatch(/HTTP 404 .*flagAvatar\(\{ likelihood: true \}\)/);
      }
      expect(ok(await avatar.solve(standing)).pose).toHaveLength(66); // the failure left the avatar as it was
    } finally {
      await avatar.dispose();
    }
  });

  it('missing file and missing manifest on disk', async () => {
    const dir = fresh();
    unlinkSync(join(dir, 'lra.onnx'));
    const base = pathToFileURL(`${dir}/`);
    expect((await createError(base)).url).toBe(new URL('lra.onnx', base).href);
    unlinkSync(join(dir, 'manifest.json'));
    const e = await createError(base);
    expect(e.url).toBe(new URL('manifest.json', base).href);
    expect(e.message).toMatch(/file not found/);
  });

  it('one flipped byte: SHA-256 mismatch', async () => {
    const dir = fresh();
    const bytes = readFileSync(join(dir, 'flow_generate.onnx'));
    bytes[bytes.length >> 1] ^= 0xff;
    writeFileSync(join(dir, 'flow_generate.onnx'), bytes);
    const e = await createError(pathToFileURL(`${dir}/`));
    expect(e.url).toMatch(/flow_generate\.onnx$/);
    expect(e.message).toMatch(/SHA-256 mismatch/);
  });

  it('truncated file: size mismatch', async () => {
    const dir = fresh();
    writeFileSync(join(dir, 'body-web.bin'), readFileSync(join(dir, 'body-web.bin')).subarray(0, 1000));
    const e = await createError(pathToFileURL(`${dir}/`));
    expect(e.url).toMatch(/body-web\.bin$/);
    expect(e.message).toMatch(/size mismatch/);
  });

  it('wrong manifest and model versions', async () => {
    const dir = fresh();
    rewriteManifest(dir, (m) => (m.model_version = 'flag-9-future'));
    const e = await createError(pathToFileURL(`${dir}/`));
    expect(e.url).toMatch(/manifest\.json$/);
    expect(e.message).toMatch(/unsupported model version/);
  });

  it('body asset of another body version', async () => {
    const dir = fresh();
    rewriteManifest(dir, (m) => (m.body_version = '1.9.9'));
    const e = await createError(pathToFileURL(`${dir}/`));
    expect(e.url).toMatch(/body-web\.bin$/);
    expect(e.message).toMatch(/does not match manifest\.json/);
  });

  it.each(['auto', 'onnxruntime'] as const)('listed and hashed but not a model: refused (backend %s)', async (backend) => {
    const dir = fresh();
    replaceListed(dir, 'lra.onnx', new TextEncoder().encode('definitely not protobuf'));
    const e = await createError(pathToFileURL(`${dir}/`), { backend });
    expect(e.url).toMatch(/lra\.onnx$/);
    expect(e.message).toMatch(backend === 'auto' ? /the TypeScript engine could not open the model: .*lra\.onnx/ : /onnxruntime could not open the model/);
  });

  it('a model with the wrong signature', async () => {
    const dir = fresh();
    // flow_generate where lra should be: valid ONNX, wrong inputs and outputs.
    replaceListed(dir, 'lra.onnx', readFileSync(join(dir, 'flow_generate.onnx')));
    const e = await createError(pathToFileURL(`${dir}/`));
    expect(e.url).toMatch(/lra\.onnx$/);
    expect(e.message).toMatch(/unexpected model signature/);
  });
});
