// The manifest's optional `contacts` entry: a model set's contact net for `feet: 'plant'`, its file
// (listed in `files`) and the input the library computes for it. With one, create() fetches and checks
// contacts.onnx with the other assets and each stream's contacts come from it (LearnedContacts); without
// one the avatar's contact source is the kinematic estimate.
import { createHash } from 'node:crypto';
import { copyFileSync, mkdtempSync, readdirSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { pathToFileURL } from 'node:url';
import { afterAll, describe, expect, it } from 'vitest';
import { FlagAvatar, FlagLoadError, type FootContacts, KinematicContacts, MODEL_FOLDERS } from '../../web/src/index.js';
import { FlagModelError } from '../../web/src/errors/index.js';
import { CONTACT_FEATURES, ContactNet, LearnedContacts } from '../../web/src/feet/index.js';
import { parseManifest } from '../../web/src/loading/manifest.js';
import { createRejection, modelsDir, ok, standing, thrown } from './avatar-helpers.js';
import { bytesField as field, intField as int, str } from './protobuf-writer.js';

const URL_ = 'https://example.test/models/manifest.json';
const read = (set: string) => JSON.parse(readFileSync(join(modelsDir, set, 'manifest.json'), 'utf8')) as Record<string, unknown>;
// The default set's manifest without its contact net: the tests add nets of their own.
const bare = (() => {
  const { contacts: _, ...m } = read('');
  return { ...m, files: (m.files as { name: string }[]).filter((f) => f.name !== 'contacts.onnx') };
})();
const listed = { name: 'contacts.onnx', bytes: 100, sha256: '0'.repeat(64) };
const entry = { file: 'contacts.onnx', feature_version: 1, features: 48, tau: 0.1, hidden: [32, 32], outputs: ['left', 'right'] };
const withNet = (patch: Record<string, unknown> = {}, files: unknown[] = [...bare.files, listed]) => ({ ...bare, files, contacts: { ...entry, ...patch } });

describe("manifest.json's contacts entry", () => {
  it('is read where a set ships a contact net', () => {
    expect(parseManifest(withNet(), URL_).contacts).toEqual({ file: 'contacts.onnx', featureVersion: 1, features: 48, tau: 0.1 });
  });

  it('is null where a set has none (absent or null)', () => {
    expect(parseManifest({ ...bare, contacts: null }, URL_).contacts).toBeNull();
    const { contacts: _, ...none } = withNet();
    expect(parseManifest(none, URL_).contacts).toBeNull();
  });

  it('reads every shipped set: each has a net, listed among its files', () => {
    for (const set of Object.values(MODEL_FOLDERS)) {
      const m = parseManifest(read(set), URL_);
      expect(m.contacts).not.toBeNull();
      expect(m.files.map((f) => f.name)).toContain(m.contacts!.file);
    }
  });

  it.each([
    ['not an object', { contacts: [1] }, /contacts must be an object/],
    ['a path for a file', withNet({ file: '../contacts.onnx' }), /contacts\.file must be a plain file name/],
    ['a file the manifest does not list', withNet({}, bare.files), /contacts\.file is "contacts\.onnx", which files does not list/],
    ['a feature version the library does not compute', withNet({ feature_version: 2 }), /unsupported contacts\.feature_version 2 \(this library computes version 1\)/],
    ['no feature count', withNet({ features: undefined }), /contacts\.features/],
    ['another feature count', withNet({ features: 47 }), /contacts\.features is 47; feature version 1 has 48/],
    ['a zero time constant', withNet({ tau: 0 }), /contacts\.tau/],
    ['outputs in another order', withNet({ outputs: ['right', 'left'] }), /contacts\.outputs/],
  ])('rejects %s, naming the manifest URL', (_label, manifest, message) => {
    const e = thrown(() => parseManifest({ ...bare, ...manifest }, URL_), FlagLoadError);
    expect(e.url).toBe(URL_);
    expect(e.message).toMatch(message);
  });
});

// A one-layer ONNX contact net, written by hand: features -> Gemm -> Sigmoid.
const tensor = (name: string, dims: number[], data: number[]): number[] =>
  [...dims.flatMap((d) => int(1, d)), ...int(2, 1), ...str(8, name), ...field(9, [...new Uint8Array(new Float32Array(data).buffer)])];
const node = (op: string, ins: string[], out: string): number[] => [...ins.flatMap((i) => str(1, i)), ...str(2, out), ...str(4, op)];

/** contacts.onnx of a net whose weights are `w` (48 x 2, row-major) and `b` (2), with its metadata. */
function contactNetBytes(w: number[], b: number[], tau: number): Uint8Array {
  const graph = [
    ...field(1, node('Gemm', ['features', 'W', 'b'], 'h')),
    ...field(1, node('Sigmoid', ['h'], 'contacts')),
    ...field(5, tensor('W', [CONTACT_FEATURES, 2], w)),
    ...field(5, tensor('b', [2], b)),
    ...field(11, str(1, 'features')),
    ...field(12, str(1, 'contacts')),
  ];
  const meta = [['tau', String(tau)], ['feature_version', '1']].flatMap(([k, v]) => field(14, [...str(1, k), ...str(2, v)]));
  return new Uint8Array([...int(1, 8), ...field(7, graph), ...meta]);
}

const sha = (bytes: Uint8Array) => createHash('sha256').update(bytes).digest('hex');

describe('create() with a model set that ships a contact net', () => {
  const dirs: string[] = [];
  afterAll(() => {
    for (const d of dirs) rmSync(d, { recursive: true, force: true });
  });

  /**
   * The default set's models and body in a folder of their own, with `onnx` as its contacts.onnx
   * (listed with `listedBytes`' size and digest), or without a contact net.
   */
  function setWithNet(onnx: Uint8Array | null, listedBytes: Uint8Array | null = onnx): URL {
    const dir = mkdtempSync(join(tmpdir(), 'flag-contacts-'));
    dirs.push(dir);
    for (const f of readdirSync(modelsDir, { withFileTypes: true })) {
      if (f.isFile() && f.name !== 'body.bin' && f.name !== 'contacts.onnx') copyFileSync(join(modelsDir, f.name), join(dir, f.name));
    }
    const m: Record<string, unknown> = { ...bare };
    if (onnx && listedBytes) {
      writeFileSync(join(dir, 'contacts.onnx'), onnx);
      m.files = [...bare.files, { name: 'contacts.onnx', bytes: listedBytes.length, sha256: sha(listedBytes) }];
      m.contacts = { ...entry, tau: 0.08 };
    }
    writeFileSync(join(dir, 'manifest.json'), JSON.stringify(m));
    return pathToFileURL(`${dir}/`);
  }

  // Small weights of both signs, so the probabilities move with the body.
  const w = Array.from({ length: CONTACT_FEATURES * 2 }, (_, i) => 0.05 * Math.sin(1.7 * i + 0.3));
  const bytes = contactNetBytes(w, [0.4, -0.3], 0.2);
  const frame = (i: number) => ({ ...standing, head: { ...standing.head, position: [0.3 + 0.04 * Math.sin(i / 5), 1.62, -0.5 - 0.01 * i] as [number, number, number] } });

  it("fetches and checks contacts.onnx, and the stream's contacts are the net's over the body before planting", async () => {
    const avatar = await FlagAvatar.create({ modelBaseUrl: setWithNet(bytes), warmup: 0 });
    try {
      expect(avatar.manifest.contacts).toEqual({ file: 'contacts.onnx', featureVersion: 1, features: CONTACT_FEATURES, tau: 0.08 });
      // The same net, features and time constant (the manifest's) run independently on the decoded bodies.
      const reference = new LearnedContacts(ContactNet.fromBytes(bytes), { tau: 0.08 });
      let worst = 0;
      const seen: FootContacts[] = [];
      for (let i = 0; i < 20; i++) {
        const time = 1000 + (i * 1000) / 30;
        const r = ok(await avatar.solve(frame(i), { feet: 'plant', time, seed: 1 }));
        const want = reference.estimate({ joints: r.decoded.joints, time: time / 1000, floor: 0, restart: false });
        expect(r.contacts).not.toBeNull();
        seen.push(r.contacts!);
        worst = Math.max(worst, Math.abs(r.contacts!.left - want.left), Math.abs(r.contacts!.right - want.right));
        expect(r.feet!.left.contact).toBe(r.contacts!.left);
      }
      expect(worst).toBeLessThan(1e-12);
      // Probabilities, not 0/1 guesses, and they change with the body.
      expect(seen.every((c) => c.left > 0 && c.left < 1 && c.right > 0 && c.right < 1)).toBe(true);
      expect(new Set(seen.map((c) => c.left.toFixed(9))).size).toBeGreaterThan(1);
      // reset() restarts the net's features too: the next frame is its first again.
      avatar.reset();
      const fresh = new LearnedContacts(ContactNet.fromBytes(bytes), { tau: 0.08 });
      const r = ok(await avatar.solve(frame(3), { feet: 'plant', time: 9000, seed: 1 }));
      const want = fresh.estimate({ joints: r.decoded.joints, time: 9, floor: 0, restart: true });
      expect(Math.abs(r.contacts!.left - want.left)).toBeLessThan(1e-12);
    } finally {
      await avatar.dispose();
    }
  });

  it('a contactSource of the caller replaces the net', async () => {
    const avatar = await FlagAvatar.create({ modelBaseUrl: setWithNet(bytes), warmup: 0, feet: { contactSource: new KinematicContacts() } });
    try {
      const r = ok(await avatar.solve(frame(0), { feet: 'plant', time: 1000, seed: 1 }));
      expect([0, 1]).toContain(r.contacts!.left);
      expect([0, 1]).toContain(r.contacts!.right);
    } finally {
      await avatar.dispose();
    }
  });

  it('a set without a net: the kinematic estimate (0 or 1)', async () => {
    const avatar = await FlagAvatar.create({ modelBaseUrl: setWithNet(null), warmup: 0 });
    try {
      expect(avatar.manifest.contacts).toBeNull();
      const r = ok(await avatar.solve(frame(0), { feet: 'plant', time: 1000, seed: 1 }));
      expect([0, 1]).toContain(r.contacts!.left);
    } finally {
      await avatar.dispose();
    }
  });

  it('a contacts.onnx that is not the one listed: FlagLoadError naming its URL', async () => {
    const other = contactNetBytes(w, [0, 0], 0.2);
    const base = setWithNet(other, bytes);
    const e = await createRejection({ modelBaseUrl: base, warmup: 0 }, FlagLoadError);
    expect(e.url).toBe(new URL('contacts.onnx', base).href);
    expect(e.message).toMatch(/size mismatch|SHA-256 mismatch/);
  });

  it('a listed contacts.onnx the library cannot run: FlagModelError naming it', async () => {
    const base = setWithNet(new Uint8Array([8, 8, 0x3a, 2, 1, 2]));
    const e = await createRejection({ modelBaseUrl: base, warmup: 0 }, FlagModelError);
    expect(e.model).toBe(new URL('contacts.onnx', base).href);
  });
});
