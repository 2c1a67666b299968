// The learned contact estimate in the library: the features, contacts.onnx run without onnxruntime and
// LearnedContacts, against the golden vectors of export/flag_avatar/feet (tests/fixtures/contacts.json).
import { readFileSync } from 'node:fs';
import { resolve } from 'node:path';
import { describe, expect, it } from 'vitest';
import { FlagModelError } from '../../web/src/errors/index.js';
import { CONTACT_FEATURES, ContactFeatures, ContactNet, LearnedContacts } from '../../web/src/feet/index.js';
import { loadFixture } from './fixtures.js';
import { bytesField, intField, str } from './protobuf-writer.js';

interface ContactsFixture {
  onnx: string;
  tau: number;
  floor: number;
  time: number[];
  restart: boolean[];
  joints: number[][];
  features: number[][];
  contacts: number[][];
}

const fx = loadFixture<ContactsFixture>('contacts.json');
const onnxBytes = readFileSync(resolve(import.meta.dirname, '../..', fx.onnx));
const frame = (i: number) => ({ joints: fx.joints[i], time: fx.time[i], floor: fx.floor, restart: fx.restart[i] });

const floats = (xs: number[]): number[] => [...new Uint8Array(new Float32Array(xs).buffer)];
const tensor = (name: string, dims: number[], data: number[]): number[] => [...dims.flatMap((d) => intField(1, d)), ...intField(2, 1), ...str(8, name), ...bytesField(9, floats(data))];
const node = (op: string, ins: string[], outs: string[], attrs: number[][] = []): number[] => [...ins.flatMap((i) => str(1, i)), ...outs.flatMap((o) => str(2, o)), ...str(4, op), ...attrs.flatMap((a) => bytesField(5, a))];
const model = (nodes: number[][], inits: number[][], input = 'x', output = 'y', meta: [string, string][] = []): Uint8Array =>
  new Uint8Array([
    ...intField(1, 8),
    ...bytesField(7, [...nodes.flatMap((n) => bytesField(1, n)), ...inits.flatMap((t) => bytesField(5, t)), ...bytesField(11, str(1, input)), ...bytesField(12, str(1, output))]),
    ...meta.flatMap(([k, v]) => bytesField(14, [...str(1, k), ...str(2, v)])),
  ]);

describe('contact features', () => {
  it('match the Python feature function frame by frame, restart and uneven frame times included', () => {
    const f = new ContactFeatures(fx.tau);
    const out = new Float64Array(CONTACT_FEATURES);
    expect(CONTACT_FEATURES).toBe(48);
    let worst = 0;
    fx.time.forEach((_, i) => {
      f.write(frame(i), out);
      out.forEach((v, k) => (worst = Math.max(worst, Math.abs(v - fx.features[i][k]))));
    });
    expect(worst).toBeLessThan(1e-12);
  });

  it('reset() forgets the velocity like a restart does', () => {
    const a = new ContactFeatures(fx.tau);
    const out = new Float64Array(CONTACT_FEATURES);
    for (let i = 0; i < 10; i++) a.write(frame(i), out);
    a.reset();
    a.write(frame(10), out);
    const b = new ContactFeatures(fx.tau);
    const ref = new Float64Array(CONTACT_FEATURES);
    b.write({ ...frame(10), restart: true }, ref);
    expect([...out]).toEqual([...ref]);
    expect(out.slice(22, 46).every((v) => v === 0)).toBe(true);
  });
});

describe('ContactNet', () => {
  const net = ContactNet.fromBytes(onnxBytes);

  it('reads contacts.onnx (48 features -> 2 probabilities, tau from its metadata) and matches torch', () => {
    expect(net.inputSize).toBe(48);
    expect(net.outputSize).toBe(2);
    expect(net.tau).toBe(fx.tau);
    expect(net.featureVersion).toBe(1);
    const y = new Float64Array(2);
    let worst = 0;
    fx.features.forEach((x, i) => {
      net.run(x, y);
      worst = Math.max(worst, Math.abs(y[0] - fx.contacts[i][0]), Math.abs(y[1] - fx.contacts[i][1]));
    });
    expect(worst).toBeLessThan(1e-5);
  });

  it('runs MatMul and Add graphs as Gemm ones', () => {
    const w = [1, 2, 3, -1, 0.5, 0]; // [3, 2]
    const m = model([node('MatMul', ['x', 'w'], ['h']), node('Add', ['b', 'h'], ['a']), node('Relu', ['a'], ['y'])], [tensor('w', [3, 2], w), tensor('b', [2], [0.5, -10])]);
    const g = ContactNet.fromBytes(m);
    const y = [0, 0];
    g.run([1, 1, 1], y);
    expect(y[0]).toBeCloseTo(1 + 3 + 0.5 + 0.5, 6);
    expect(y[1]).toBe(0);
    const gemm = model([node('Gemm', ['x', 'w', 'b'], ['y'], [[...str(1, 'transB'), ...intField(3, 1), ...intField(20, 2)]])], [tensor('w', [1, 3], [1, 2, 3]), tensor('b', [1], [1])]);
    const z = [0];
    ContactNet.fromBytes(gemm).run([1, 1, 1], z);
    expect(z[0]).toBeCloseTo(7, 6);
  });

  it('refuses bad bytes and unsupported operators with a FlagModelError naming the file', () => {
    expect(() => ContactNet.fromBytes(new Uint8Array(0))).toThrow(FlagModelError);
    expect(() => ContactNet.fromBytes(onnxBytes.subarray(0, 100))).toThrow(FlagModelError);
    expect(() => ContactNet.fromBytes(new Uint8Array([0x0a, 0xff]), 'x.onnx')).toThrow(/x\.onnx/);
    const tanh = model([node('Tanh', ['x'], ['y'])], []);
    expect(() => ContactNet.fromBytes(tanh)).toThrow(/unsupported operator 'Tanh'/);
    const wrongShape = model([node('Gemm', ['x', 'w', 'b'], ['y'])], [tensor('w', [3, 2], [1, 2, 3, 4, 5, 6]), tensor('b', [3], [0, 0, 0])]);
    expect(() => ContactNet.fromBytes(wrongShape)).toThrow(FlagModelError);
    try {
      ContactNet.fromBytes(tanh, 'feet.onnx');
    } catch (e) {
      expect(e).toBeInstanceOf(FlagModelError);
      expect((e as FlagModelError).model).toBe('feet.onnx');
    }
  });
});

describe('LearnedContacts', () => {
  it('gives the torch probabilities of the stream, frame by frame', () => {
    const source = new LearnedContacts(ContactNet.fromBytes(onnxBytes));
    let worst = 0;
    fx.time.forEach((_, i) => {
      const c = source.estimate(frame(i));
      worst = Math.max(worst, Math.abs(c.left - fx.contacts[i][0]), Math.abs(c.right - fx.contacts[i][1]));
    });
    expect(worst).toBeLessThan(1e-5);
    source.reset();
    const again = source.estimate(frame(0));
    expect(again.left).toBeCloseTo(fx.contacts[0][0], 5);
  });

  it('refuses a net of the wrong size or feature version, or one without a tau', () => {
    const small = model([node('Gemm', ['x', 'w'], ['y'])], [tensor('w', [3, 2], [1, 2, 3, 4, 5, 6])], 'x', 'y', [['tau', '0.1']]);
    expect(() => new LearnedContacts(ContactNet.fromBytes(small))).toThrow(/48/);
    const w48 = new Array(96).fill(0);
    const noTau = model([node('Gemm', ['x', 'w'], ['y'])], [tensor('w', [48, 2], w48)]);
    expect(() => new LearnedContacts(ContactNet.fromBytes(noTau))).toThrow(/tau/);
    expect(new LearnedContacts(ContactNet.fromBytes(noTau), { tau: 0.1 }).estimate(frame(0))).toEqual({ left: 0, right: 0 });
    const v2 = model([node('Gemm', ['x', 'w'], ['y'])], [tensor('w', [48, 2], w48)], 'x', 'y', [['tau', '0.1'], ['feature_version', '2']]);
    expect(() => new LearnedContacts(ContactNet.fromBytes(v2))).toThrow(/feature version 2/);
  });
});
