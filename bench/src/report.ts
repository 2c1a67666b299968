// Turns the raw measurements of one `npm run bench` into docs/bench.json (machine-readable) and
// docs/bench.md. Pure functions, so the summary rules (ratios, target checks) are unit-tested.
import { SETTLE_WINDOW_MS, type SettleWindow, type Summary, summarize } from './stats.js';
import type { OpName, TemporalSolves, WorkloadResult } from './workload.js';
import type { SoakResult } from './soak.js';

export const BACKENDS = ['chromium-wasm-1t', 'chromium-wasm-mt', 'chromium-webgpu', 'node-wasm-1t', 'onnxruntime-native-1t', 'torch-eager-1t'] as const;
export type BackendName = (typeof BACKENDS)[number];
export const NATIVE = 'onnxruntime-native-1t' satisfies BackendName;

/** Targets from the product brief. */
export const TARGETS = {
  frameMs90Hz: 1000 / 90,
  solveMsMedianWasm1t: 2,
  fitLatentMsMedianWasm1t: 4,
  skinMsMedian: 1,
  assetsBytes: 8_000_000,
  coldFirstSolveMs: 1500,
  coldWarmFirstSolveMs: 800,
  coldBytesOnWire: 6_000_000,
  coldDistBytes: 20_000_000,
  plantedSolveMsMedianWasm1t: 2.5,
} as const;

export interface Unavailable {
  readonly available: false;
  readonly reason: string;
}

export interface NativeBackendRaw {
  readonly ops: Record<string, Summary>;
  readonly session_create_ms: number;
  readonly pose0: number[];
  readonly fk: string;
  readonly model_source?: string;
}

export interface QuantRaw {
  readonly files: Record<string, { path: string; bytes: number }>;
  readonly native_ops: Record<string, Summary>;
  readonly accuracy: {
    frames: string;
    pose_max_abs_diff_rad: number;
    pose_mean_abs_diff_rad: number;
    joint_mean_diff_mm: number;
    val_mpjpe_mm?: { frames: number; fp32: number; variant: number; difference: number; fk: string };
  };
}

/** bench/native.py's output. */
export interface NativeRaw {
  readonly versions: Record<string, string>;
  readonly inputs: string;
  readonly skeleton: string;
  readonly backends: Record<'onnxruntime-native-1t' | 'torch-eager-1t', NativeBackendRaw>;
  readonly quantized?: Record<string, QuantRaw | Unavailable>;
}

/** One load of the consumer app's production build (tests/e2e/fixtures/consumer-app). */
export interface ColdRun {
  /**
   * 'empty': a new browser profile's first visit; 'warm': the same profile coming back after it;
   * 'warm-private': a private window (in-memory HTTP cache) loading the page a second time.
   */
  readonly cache: 'empty' | 'warm' | 'warm-private';
  readonly worker: boolean;
  readonly numThreads: number;
  /** ms after navigation start when the first solve returned (performance.now() in the page). */
  readonly firstSolveAtMs: number;
  readonly createMs: number;
  /** Body bytes the server sent for this load, the page's workers included, and the .wasm part of it. */
  readonly bytesFetched: number;
  readonly wasmBytesFetched: number;
  readonly requests: { path: string; bytes: number }[];
  /** Body bytes the server sent while a second create() ran in the same page (empty-cache runs). */
  readonly repeatCreateBytes?: number;
}

/** What the consumer build's cold loads measure, or why they did not run. */
export type ColdRaw = { readonly runs: ColdRun[]; readonly wasmFiles: Record<string, number>; readonly distBytes: number } | Unavailable;

export interface Machine {
  readonly cpu: string;
  readonly cores: number;
  readonly cpuFlags: string[];
  readonly ramBytes: number;
  readonly os: string;
  readonly kernel: string;
  readonly node: string;
  readonly chromium: string;
  readonly onnxruntimeWeb: string;
  readonly vite: string;
  readonly python: Record<string, string>;
}

export interface RawResults {
  readonly generated: string;
  readonly durationS: number;
  readonly quick: boolean;
  readonly machine: Machine;
  readonly loadavg: { readonly start: number[]; readonly end: number[]; readonly samples: number[][]; readonly steps: Record<string, number> };
  readonly timing: { warmup: number; warmupMs: number; settleMs: number; iterations: number; sampleIterations: number };
  readonly manifest: { model_version: string; body_version: string };
  readonly assets: { name: string; bytes: number }[];
  readonly native: NativeRaw;
  readonly node: WorkloadResult | Unavailable;
  readonly chromium1t: WorkloadResult | Unavailable;
  readonly chromiumMt: WorkloadResult | Unavailable;
  readonly mtThreads: number;
  readonly webgpu: { readonly hardware: Unavailable | WorkloadResult; readonly software: (Unavailable | WorkloadResult) & { adapter?: string } };
  readonly cold: ColdRaw;
  readonly soak: { readonly node: SoakResult | Unavailable; readonly chromium: SoakResult | Unavailable };
}

const r3 = (x: number): number => Math.round(x * 1000) / 1000;
const isUnavailable = (x: unknown): x is Unavailable => typeof x === 'object' && x !== null && (x as Unavailable).available === false;

type Stat = { median: number; p95: number };
const stat = (s: Summary): Stat => ({ median: r3(s.median), p95: r3(s.p95) });

export interface BackendEntry {
  readonly available: true;
  readonly what: string;
  readonly solve_ms_median: number;
  readonly solve_ms_p95: number;
  /** Fastest call: close to the uncontended cost when the machine is busy. */
  readonly solve_ms_min: number;
  readonly ratio_to_native: number;
  /** LRA + flow run back to back on the sessions directly (no FK, no library). */
  readonly models_ms_median: number;
  readonly models_ms_p95: number;
  readonly models_ratio_to_native: number;
  readonly profile_ms: Record<string, Stat>;
  readonly sample: Record<string, { ms_median: number; ms_p95: number; poses_per_s: number }>;
  /** solve() with fit: 'latent' (default settings) in a 72 Hz stream. */
  readonly fit_latent_median_ms?: number;
  /** solve() with each post-process option (fit_latent, fit_ik, fit_latent_ik, smooth). */
  readonly options_ms?: Record<string, Stat>;
  /**
   * solve() with the temporal model set (public/models/temporal/), the input frames streamed with 30 Hz
   * timestamps: history window, temporal.onnx, LRA, flow, FK. Measured in chromium-wasm-1t only.
   */
  readonly temporal_solve_median_ms?: number;
  readonly temporal_solve_p95_ms?: number;
  /**
   * The same temporal stream with `feet: 'plant'`: contact estimate, held feet, crouch, leg IK and the
   * floor on top. Measured in chromium-wasm-1t only.
   */
  readonly planted_solve_median_ms?: number;
  readonly planted_solve_p95_ms?: number;
  readonly skin_ms_median: number | null;
  readonly skin_ms_p95: number | null;
  readonly skin_vertices_only_ms_median?: number;
  readonly skin_vertices?: number;
  readonly skin_note?: string;
  readonly session_create_ms: number;
  readonly first_solve_ms?: number;
  /** Solve latency per second after the first solve (V8 tier-up), and when it settled. */
  readonly settle?: { window_ms: number; medians_ms: number[]; steady_after_ms: number | null };
  readonly pose_max_abs_diff_vs_native: number;
  readonly runtime: Record<string, unknown>;
}

function maxAbsDiff(a: readonly number[], b: readonly number[]): number {
  if (a.length !== b.length) return Number.NaN;
  let m = 0;
  for (let i = 0; i < a.length; i++) m = Math.max(m, Math.abs(a[i] - b[i]));
  return m;
}

function sampleEntry(k: number, s: Summary) {
  return { ms_median: r3(s.median), ms_p95: r3(s.p95), poses_per_s: Math.round((k * 1000) / s.median) };
}

/** Start of the first window from which every window's median is within 1.5x the steady-state median. */
export function steadyAfter(windows: readonly SettleWindow[], steadyMedian: number): number | null {
  let since: number | null = null;
  for (const w of windows) {
    if (w.medianMs <= 1.5 * steadyMedian) since ??= w.startMs;
    else since = null;
  }
  return since === null ? null : Math.round(since);
}

function fromWorkload(w: WorkloadResult, what: string, native: NativeBackendRaw): BackendEntry {
  const nSolve = native.ops.solve.median;
  const nModels = native.ops.models.median;
  const profile: Record<string, Stat> = {};
  for (const k of Object.keys(w.profile) as OpName[]) profile[k] = stat(w.profile[k]);
  for (const [k, s] of Object.entries(w.profileGenerateBatch)) profile[`generate_${k}`] = stat(s);
  const sample: BackendEntry['sample'] = {};
  for (const [k, s] of Object.entries(w.sample)) sample[k] = sampleEntry(Number(k.slice(1)), s);
  return {
    available: true,
    what,
    solve_ms_median: r3(w.solve.median),
    solve_ms_p95: r3(w.solve.p95),
    solve_ms_min: r3(w.solve.min),
    ratio_to_native: r3(w.solve.median / nSolve),
    models_ms_median: r3(w.profile.models.median),
    models_ms_p95: r3(w.profile.models.p95),
    models_ratio_to_native: r3(w.profile.models.median / nModels),
    profile_ms: profile,
    sample,
    ...(w.options
      ? {
          fit_latent_median_ms: r3(w.options.fit_latent.median),
          options_ms: Object.fromEntries(Object.entries(w.options).map(([k, v]) => [k, stat(v)])),
        }
      : {}),
    ...(w.temporalSolve ? temporalEntry(w.temporalSolve) : {}),
    skin_ms_median: w.skinning.available ? r3(w.skinning.summary.median) : null,
    skin_ms_p95: w.skinning.available ? r3(w.skinning.summary.p95) : null,
    ...(w.skinning.available
      ? {
          skin_vertices_only_ms_median: r3(w.skinning.verticesOnly.median),
          skin_vertices: w.skinning.vertices,
          skin_note: `FlagBody.pose(): FK + skinning of ${w.skinning.vertices} vertices with normals${w.skinning.poseCorrectives ? ' and pose correctives' : ''}`,
        }
      : { skin_note: w.skinning.reason }),
    session_create_ms: r3(w.createMs),
    first_solve_ms: r3(w.firstSolveMs),
    settle: {
      window_ms: SETTLE_WINDOW_MS,
      medians_ms: w.settle.map((x) => r3(x.medianMs)),
      steady_after_ms: steadyAfter(w.settle, w.solve.median),
    },
    pose_max_abs_diff_vs_native: maxAbsDiff(w.pose0, native.pose0),
    runtime: { ...w.runtime },
  };
}

function temporalEntry(s: TemporalSolves): Pick<BackendEntry, 'temporal_solve_median_ms' | 'temporal_solve_p95_ms' | 'planted_solve_median_ms' | 'planted_solve_p95_ms'> {
  return {
    temporal_solve_median_ms: r3(s.solve.median),
    temporal_solve_p95_ms: r3(s.solve.p95),
    planted_solve_median_ms: r3(s.planted.median),
    planted_solve_p95_ms: r3(s.planted.p95),
  };
}

const PLANTED_TARGET = "planted solve median (temporal set, feet: 'plant'), chromium-wasm-1t";

function plantedTarget(c1: BackendEntry | UnavailableEntry): TargetCheck {
  return check(PLANTED_TARGET, TARGETS.plantedSolveMsMedianWasm1t, c1.available ? ((c1 as BackendEntry).planted_solve_median_ms ?? null) : null, 'ms');
}

function fromNative(n: NativeBackendRaw, what: string, native: NativeBackendRaw): BackendEntry {
  const profile: Record<string, Stat> = {};
  for (const k of ['lra', 'generate', 'normalize', 'fk', 'models', 'solve']) if (n.ops[k]) profile[k === 'solve' ? 'models_fk' : k] = stat(n.ops[k]);
  const sample: BackendEntry['sample'] = {};
  for (const [k, s] of Object.entries(n.ops)) if (k.startsWith('sample_k')) sample[k.slice(7)] = sampleEntry(Number(k.slice(8)), s);
  return {
    available: true,
    what: `${what}; FK: ${n.fk}`,
    solve_ms_median: r3(n.ops.solve.median),
    solve_ms_p95: r3(n.ops.solve.p95),
    solve_ms_min: r3(n.ops.solve.min),
    ratio_to_native: r3(n.ops.solve.median / native.ops.solve.median),
    models_ms_median: r3(n.ops.models.median),
    models_ms_p95: r3(n.ops.models.p95),
    models_ratio_to_native: r3(n.ops.models.median / native.ops.models.median),
    profile_ms: profile,
    sample,
    skin_ms_median: null,
    skin_ms_p95: null,
    skin_note: 'not measured on this backend (the browser/Node library skins; see chromium-wasm-1t)',
    session_create_ms: r3(n.session_create_ms),
    pose_max_abs_diff_vs_native: maxAbsDiff(n.pose0, native.pose0),
    runtime: n.model_source ? { model_source: n.model_source } : {},
  };
}

/** A backend that did not run; WebGPU may still carry a software-adapter measurement for reference. */
export interface UnavailableEntry extends Unavailable {
  readonly software_adapter?: (BackendEntry & { adapter?: string }) | Unavailable;
}

export interface TargetCheck {
  readonly target: string;
  readonly limit: number;
  readonly value: number | null;
  readonly unit: string;
  readonly met: boolean | null;
  /** value - limit when missed (same unit), 0 when met, null when not measured. */
  readonly over_by: number | null;
}

function check(target: string, limit: number, value: number | null, unit: string): TargetCheck {
  if (value === null || !Number.isFinite(value)) return { target, limit, value: null, unit, met: null, over_by: null };
  const met = value <= limit;
  return { target, limit, value: r3(value), unit, met, over_by: met ? 0 : r3(value - limit) };
}

const LIB_SOLVE = 'FlagAvatar.solve() on the calling thread (worker: false): canonical frame, LRA, flow at z = mu, FK, result objects';

export function buildSummary(raw: RawResults) {
  const native = raw.native.backends[NATIVE];
  const backends: Record<BackendName, BackendEntry | UnavailableEntry> = {
    'chromium-wasm-1t': isUnavailable(raw.chromium1t) ? raw.chromium1t : fromWorkload(raw.chromium1t, `${LIB_SOLVE}; onnxruntime-web WASM, 1 thread`, native),
    'chromium-wasm-mt': isUnavailable(raw.chromiumMt)
      ? raw.chromiumMt
      : fromWorkload(raw.chromiumMt, `${LIB_SOLVE}; onnxruntime-web WASM, ${raw.mtThreads} threads (crossOriginIsolated)`, native),
    'chromium-webgpu': isUnavailable(raw.webgpu.hardware)
      ? {
          ...raw.webgpu.hardware,
          ...(isUnavailable(raw.webgpu.software)
            ? { software_adapter: raw.webgpu.software }
            : { software_adapter: { adapter: raw.webgpu.software.adapter, ...fromWorkload(raw.webgpu.software, `${LIB_SOLVE}; onnxruntime-web WebGPU EP on a software (CPU-emulated) adapter`, native) } }),
        }
      : fromWorkload(raw.webgpu.hardware, `${LIB_SOLVE}; onnxruntime-web WebGPU EP`, native),
    'node-wasm-1t': isUnavailable(raw.node) ? raw.node : fromWorkload(raw.node, `${LIB_SOLVE}; onnxruntime-web WASM in Node, 1 thread`, native),
    'onnxruntime-native-1t': fromNative(native, 'onnxruntime (Python, CPU EP, 1 intra-op thread): LRA, flow at z = mu, FK', native),
    'torch-eager-1t': fromNative(raw.native.backends['torch-eager-1t'], 'PyTorch eager (torch.set_num_threads(1), inference_mode): LRA, flow at z = mu, FK', native),
  };
  const assetsBytes = raw.assets.reduce((a, f) => a + f.bytes, 0);
  const c1 = backends['chromium-wasm-1t'];
  const skin = c1.available ? (c1 as BackendEntry).skin_ms_median : null;
  const targets: TargetCheck[] = [
    check('solve median, chromium-wasm-1t', TARGETS.solveMsMedianWasm1t, c1.available ? (c1 as BackendEntry).solve_ms_median : null, 'ms'),
    check('solve p95 within one 90 Hz frame, chromium-wasm-1t', TARGETS.frameMs90Hz, c1.available ? (c1 as BackendEntry).solve_ms_p95 : null, 'ms'),
    check('solve with the latent fit, median, chromium-wasm-1t', TARGETS.fitLatentMsMedianWasm1t, c1.available ? ((c1 as BackendEntry).fit_latent_median_ms ?? null) : null, 'ms'),
    plantedTarget(c1),
    check('skinning of the web mesh, median, chromium-wasm-1t', TARGETS.skinMsMedian, skin, 'ms'),
    check('all shipped assets (public/models)', TARGETS.assetsBytes, assetsBytes, 'bytes'),
    ...coldTargets(raw.cold),
  ];
  return {
    schema: 1,
    generated: raw.generated,
    command: 'npm run bench',
    quick: raw.quick,
    duration_s: Math.round(raw.durationS),
    machine: raw.machine,
    load: {
      loadavg_start: raw.loadavg.start.map(r3),
      loadavg_end: raw.loadavg.end.map(r3),
      loadavg_1min_max: r3(Math.max(...raw.loadavg.samples.map((s) => s[0]), raw.loadavg.start[0], raw.loadavg.end[0])),
      loadavg_1min_at_step: raw.loadavg.steps,
      note: 'shared machine: other jobs may run during the bench; medians are robust to that, p95 less so',
    },
    models: { ...raw.manifest, trained: !raw.manifest.model_version.includes('random-init') },
    inputs: raw.native.inputs,
    skeleton: raw.native.skeleton,
    timing: {
      warmup: raw.timing.warmup,
      warmup_ms: raw.timing.warmupMs,
      settle_ms: raw.timing.settleMs,
      iterations: raw.timing.iterations,
      sample_iterations: raw.timing.sampleIterations,
      statistic: 'Median and p95 (linear interpolation) of per-call wall time after the warm-up calls',
    },
    backends,
    assets_bytes: assetsBytes,
    assets: raw.assets,
    cold_load: isUnavailable(raw.cold) ? raw.cold : coldLoad(raw.cold),
    soak: raw.soak,
    cold_load_node: isUnavailable(raw.node)
      ? raw.node
      : {
          what: 'fresh Node process: process start to the first solve returned (module load, file reads, integrity check, sessions)',
          first_solve_at_ms: r3(raw.node.firstSolveAtMs),
          create_ms: r3(raw.node.createMs),
          first_solve_ms: r3(raw.node.firstSolveMs),
        },
    quantized: raw.native.quantized ?? {},
    quantized_wasm: quantWasm(raw),
    targets,
  };
}

export type BenchSummary = ReturnType<typeof buildSummary>;

const COLD_TARGET_PREFIX = 'consumer build';

function coldTargets(cold: ColdRaw): TargetCheck[] {
  const runs = isUnavailable(cold) ? [] : cold.runs;
  // The worse worker mode counts.
  const worst = (cache: 'empty' | 'warm', value: (c: ColdRun) => number): number | null => {
    const medians = [false, true].flatMap((w) => {
      const mine = runs.filter((c) => c.worker === w && c.cache === cache);
      return mine.length ? [median(mine.map(value))] : [];
    });
    return medians.length ? Math.max(...medians) : null;
  };
  const repeats = runs.flatMap((c) => (c.repeatCreateBytes === undefined ? [] : [c.repeatCreateBytes]));
  return [
    check(`${COLD_TARGET_PREFIX}, empty cache: first solve after navigation (median, worse of worker on/off)`, TARGETS.coldFirstSolveMs, worst('empty', (c) => c.firstSolveAtMs), 'ms'),
    check(`${COLD_TARGET_PREFIX}, warm cache: first solve after navigation (median, worse of worker on/off)`, TARGETS.coldWarmFirstSolveMs, worst('warm', (c) => c.firstSolveAtMs), 'ms'),
    check(`${COLD_TARGET_PREFIX}, empty cache: bytes on the wire before the first solve (median, worse of worker on/off)`, TARGETS.coldBytesOnWire, worst('empty', (c) => c.bytesFetched), 'bytes'),
    check(`${COLD_TARGET_PREFIX}, warm cache: WASM bytes fetched`, 0, worst('warm', (c) => c.wasmBytesFetched), 'bytes'),
    check(`${COLD_TARGET_PREFIX}: a second create() in the page, bytes fetched (most of any run)`, 0, repeats.length ? Math.max(...repeats) : null, 'bytes'),
    check(`${COLD_TARGET_PREFIX}: size of the build (dist/)`, TARGETS.coldDistBytes, isUnavailable(cold) ? null : cold.distBytes, 'bytes'),
  ];
}

/** When `--only` last measured each part of a report (ISO times); the single stamp is older reports'. */
interface PartialStamps {
  cold_load_generated?: string;
  soak_generated?: string;
  cold_load_soak_generated?: string;
}

/** A previous report with the cold load and soak replaced by a newer measurement (`npm run bench -- --only ...`). */
export function withColdAndSoak(previous: BenchSummary, part: { cold?: ColdRaw; soak?: RawResults['soak'] }, generated: string): BenchSummary {
  const out = { ...previous } as BenchSummary & PartialStamps;
  if (part.cold) {
    out.cold_load = isUnavailable(part.cold) ? part.cold : coldLoad(part.cold);
    out.targets = [...previous.targets.filter((t) => !t.target.startsWith(COLD_TARGET_PREFIX)), ...coldTargets(part.cold)];
    out.cold_load_generated = generated;
  }
  if (part.soak) {
    out.soak = part.soak;
    out.soak_generated = generated;
  }
  const older = (previous as PartialStamps).cold_load_soak_generated;
  delete out.cold_load_soak_generated;
  if (older) {
    out.cold_load_generated ??= older;
    out.soak_generated ??= older;
  }
  return out;
}

/**
 * An earlier report with chromium-wasm-1t's temporal solves (without and with planted feet) measured
 * anew (`--only temporal`), and the planted solve's target checked again; the rest stays as it was. A
 * chromium-wasm-1t that did not run then stays unavailable.
 */
export function withTemporalSolve(previous: BenchSummary, temporal: TemporalSolves | Unavailable, generated: string): BenchSummary {
  const c1 = previous.backends['chromium-wasm-1t'];
  const out = { ...previous } as BenchSummary & { temporal_solve_generated?: string; temporal_solve_unavailable?: string };
  if (isUnavailable(temporal)) out.temporal_solve_unavailable = temporal.reason;
  else if (c1.available) {
    const entry = { ...(c1 as BackendEntry), ...temporalEntry(temporal) };
    out.backends = { ...previous.backends, 'chromium-wasm-1t': entry };
    const at = previous.targets.findIndex((t) => t.target === PLANTED_TARGET);
    // In place where an earlier run checked it, else after the latent fit's.
    const targets = previous.targets.filter((t) => t.target !== PLANTED_TARGET);
    const fit = targets.findIndex((t) => t.target.startsWith('solve with the latent fit'));
    targets.splice(at >= 0 ? at : fit >= 0 ? fit + 1 : targets.length, 0, plantedTarget(entry));
    out.targets = targets;
    delete out.temporal_solve_unavailable;
  }
  out.temporal_solve_generated = generated;
  return out;
}

/** One backend's room run: frame times per user count, pages merged (`--only room`). */
export interface RoomRaw {
  readonly numThreads: number;
  /** Per user count: every timed frame's solveFrame() wall time, ms. */
  readonly samples: Record<string, number[]>;
  readonly pages: number;
}

/** What the room section reads: each backend's runs, the frame sizes, and the send rate. */
export interface RoomRuns {
  readonly backends: Record<string, RoomRaw | Unavailable>;
  readonly bytesPerFrame: number;
  readonly maxBytesPerFrame: number;
  readonly sendHz: number;
}

/** Users the bandwidth table is worked out for. */
export const ROOM_BANDWIDTH_USERS = [16, 64, 256] as const;

/** The `room` section of bench.json from the runs. */
export function roomSection(runs: RoomRuns, generated: string): Record<string, unknown> {
  const out: Record<string, unknown> = {
    what:
      'AvatarRoom.solveFrame() per rendered frame with N remote users each sending tracker frames at 72 Hz (flag-avatar/net, both hands ' +
      'tracked): jitter-buffer sampling, one FlagAvatar.solveBatch() of all N (default model, the room defaults: z = 0 and planted feet; worker: false), the results. ' +
      'Counts interleaved in rounds on each page, pages of the two backends alternating; median and p95 over every timed frame',
    generated,
    bytes_per_frame: runs.maxBytesPerFrame,
    bytes_per_frame_sent: runs.bytesPerFrame,
    send_hz: runs.sendHz,
  };
  for (const [name, raw] of Object.entries(runs.backends)) {
    if (isUnavailable(raw)) {
      out[name] = raw;
      continue;
    }
    const entry: Record<string, unknown> = { num_threads: raw.numThreads, pages: raw.pages };
    for (const [n, samples] of Object.entries(raw.samples)) {
      const sm = summarize(samples);
      entry[n] = { frame_ms_median: r3(sm.median), frame_ms_p95: r3(sm.p95), frame_ms_min: r3(sm.min), frames: sm.n, per_avatar_ms_median: r3(sm.median / Number(n)) };
    }
    out[name] = entry;
  }
  // Payload only; docs/room.md adds the transport's per-packet overhead.
  out.bandwidth_per_user_kbit_s = Object.fromEntries(
    ROOM_BANDWIDTH_USERS.map((n) => [String(n), { receive: r3(((n - 1) * runs.maxBytesPerFrame * 8 * runs.sendHz) / 1000), send_to_relay: r3((runs.maxBytesPerFrame * 8 * runs.sendHz) / 1000) }]),
  );
  return out;
}

/** The previous report with its `room` section replaced. */
export function withRoom(previous: BenchSummary, runs: RoomRuns, generated: string): BenchSummary {
  return { ...previous, room: roomSection(runs, generated) } as BenchSummary;
}

function coldLoad(cold: Exclude<ColdRaw, Unavailable>) {
  const group = (cache: ColdRun['cache'], worker: boolean) => {
    const runs = cold.runs.filter((c) => c.cache === cache && c.worker === worker);
    if (!runs.length) return null;
    const largest = new Map<string, number>();
    for (const r of runs[0].requests) largest.set(r.path, (largest.get(r.path) ?? 0) + r.bytes);
    const repeats = runs.flatMap((c) => (c.repeatCreateBytes === undefined ? [] : [c.repeatCreateBytes]));
    return {
      runs: runs.length,
      num_threads: runs[0].numThreads,
      first_solve_at_ms_median: r3(median(runs.map((c) => c.firstSolveAtMs))),
      create_ms_median: r3(median(runs.map((c) => c.createMs))),
      bytes_fetched_median: Math.round(median(runs.map((c) => c.bytesFetched))),
      wasm_bytes_fetched_median: Math.round(median(runs.map((c) => c.wasmBytesFetched))),
      ...(repeats.length ? { repeat_create_bytes_median: Math.round(median(repeats)) } : {}),
      largest_fetched: [...largest].sort((a, b) => b[1] - a[1]).slice(0, 6).map(([path, bytes]) => ({ path, bytes })),
    };
  };
  const repeatOff = cold.runs.filter((c) => !c.worker && c.repeatCreateBytes !== undefined).map((c) => c.repeatCreateBytes as number);
  const repeatOn = cold.runs.filter((c) => c.worker && c.repeatCreateBytes !== undefined).map((c) => c.repeatCreateBytes as number);
  return {
    what:
      'the consumer app (tests/e2e/fixtures/consumer-app: Vite + three.js, the packed tarball, default options) built with vite build, ' +
      'served from localhost with COOP/COEP, Cache-Control max-age and each file brotli-compressed ahead of time (quality 11; gzip -9 for browsers without br), as a production host serves it; ' +
      'navigation start to the first solve returned. empty_cache: a new browser profile (HTTP cache on disk) visiting the page, which stays open 10 s; ' +
      'warm_cache: the same profile loading the page again; warm_cache_private: a private window (in-memory HTTP cache) loading it a second time. ' +
      'Bytes: body bytes the server sent before the first solve (compressed), workers included. repeat_create_bytes: what the server sent while the page, after its first solves, created a second avatar beside the first',
    dist_bytes: cold.distBytes,
    wasm_files_in_build: cold.wasmFiles,
    repeat_create_bytes: repeatOff.length ? Math.max(...repeatOff) : null,
    repeat_create_bytes_worker: repeatOn.length ? Math.max(...repeatOn) : null,
    worker_off: { empty_cache: group('empty', false), warm_cache: group('warm', false), warm_cache_private: group('warm-private', false) },
    worker_on: { empty_cache: group('empty', true), warm_cache: group('warm', true), warm_cache_private: group('warm-private', true) },
  };
}

function quantWasm(raw: RawResults): Record<string, unknown> {
  const out: Record<string, unknown> = {};
  for (const [name, w] of [['chromium-wasm-1t', raw.chromium1t], ['node-wasm-1t', raw.node]] as const) {
    if (isUnavailable(w) || !w.variant) continue;
    const p = w.variant.profile;
    out[name] = {
      variant: 'int8',
      models_ms_median: r3(p.models.median),
      models_ms_p95: r3(p.models.p95),
      fp32_models_ms_median: r3(w.profile.models.median),
      lra_ms_median: r3(p.lra.median),
      generate_ms_median: r3(p.generate.median),
      pose_max_abs_diff_vs_fp32: maxAbsDiff(w.variant.pose0, w.pose0),
    };
  }
  return out;
}

export function median(xs: readonly number[]): number {
  if (xs.length === 0) return Number.NaN;
  const s = [...xs].sort((a, b) => a - b);
  const m = (s.length - 1) / 2;
  return (s[Math.floor(m)] + s[Math.ceil(m)]) / 2;
}

// -- markdown ------------------------------------------------------------------------------------
const fmt = (x: number | null | undefined, d = 2): string => (x === null || x === undefined || !Number.isFinite(x) ? '—' : x.toFixed(d));
const mb = (b: number): string => `${(b / 1e6).toFixed(2)} MB`;

export function renderMarkdown(s: BenchSummary): string {
  const L: string[] = [];
  const m = s.machine;
  const stamps = s as PartialStamps;
  const when = (iso: string | undefined): string | undefined => iso?.slice(0, 16).replace('T', ' ');
  const coldAt = when(stamps.cold_load_generated ?? stamps.cold_load_soak_generated);
  const soakAt = when(stamps.soak_generated ?? stamps.cold_load_soak_generated);
  const temporalAt = (s as { temporal_solve_generated?: string }).temporal_solve_generated;
  L.push('# Benchmarks', '');
  L.push(
    `Generated by \`npm run bench\` on ${s.generated.slice(0, 16).replace('T', ' ')} UTC in ${s.duration_s} s` +
      `${s.quick ? ' (**--quick**: few iterations, numbers are only indicative)' : ''}. ` +
      'Machine-readable: [bench.json](bench.json). Re-run the same command after new models land in `public/models/`.' +
      (coldAt ? ` The cold load section is from \`npm run bench -- --only cold\` on ${coldAt} UTC.` : '') +
      (soakAt ? ` The soak section is from \`npm run bench -- --only soak\` on ${soakAt} UTC.` : '') +
      (temporalAt ? ` The temporal and planted solves are from \`npm run bench -- --only temporal\` on ${temporalAt.slice(0, 16).replace('T', ' ')} UTC.` : ''),
    '',
  );
  L.push(
    `Models: \`${s.models.model_version}\` (${s.models.trained ? 'trained' : '**random init**: same graphs and sizes as trained ones, so timings carry over; accuracy figures do not'}), ` +
      `body \`${s.models.body_version}\`. Inputs: ${s.inputs}.`,
    '',
  );
  L.push('## Machine', '');
  L.push('| | |', '|---|---|');
  L.push(`| CPU | ${m.cpu}, ${m.cores} cores (${m.cpuFlags.join(', ') || 'no AVX2/AVX-512 flags'}) |`);
  L.push(`| RAM | ${(m.ramBytes / 2 ** 30).toFixed(1)} GiB |`);
  L.push(`| OS | ${m.os}, kernel ${m.kernel} |`);
  L.push(`| Chromium | ${m.chromium} (headless, the e2e launch flags: \`--disable-gpu\`) |`);
  L.push(`| Node | ${m.node} |`);
  L.push(`| onnxruntime-web | ${m.onnxruntimeWeb} |`);
  L.push(`| Python | ${Object.entries(m.python).map(([k, v]) => `${k} ${v}`).join(', ')} |`);
  L.push(
    `| Load (os.loadavg, 1/5/15 min) | start ${s.load.loadavg_start.map((x) => x.toFixed(2)).join(' / ')}, end ${s.load.loadavg_end.map((x) => x.toFixed(2)).join(' / ')}, ` +
      `highest 1-min during the run ${s.load.loadavg_1min_max.toFixed(2)} |`,
    `| 1-min load as each step started | ${Object.entries(s.load.loadavg_1min_at_step).map(([k, v]) => `${k} ${v.toFixed(2)}`).join(', ')} |`,
    '',
  );
  L.push(
    `The machine is shared and small (${m.cores} cores, other jobs may run at the same time). With the load below the core count, medians are ` +
      'stable and p95 and the multi-threaded run carry most of the noise; above it, the OS time-slices the bench with other work and every figure grows.',
    '',
  );
  const peak = Math.max(s.load.loadavg_1min_max, ...Object.values(s.load.loadavg_1min_at_step));
  if (peak > m.cores) {
    L.push(
      `**This run competed for the CPU: the 1-minute load reached ${peak.toFixed(1)} on ${m.cores} cores.** Medians and p95 here are inflated by ` +
        'time-slicing, ratios between backends measured at different loads are unreliable, and the `best` column (fastest call) is the closest to the ' +
        'uncontended cost. Re-run `npm run bench` on a quiet machine for figures to quote.',
      '',
    );
  }

  L.push('## Targets', '');
  L.push('| target | limit | measured | verdict |', '|---|---|---|---|');
  for (const t of s.targets) {
    const val = t.value === null ? 'not measured' : t.unit === 'bytes' ? mb(t.value) : `${fmt(t.value, 3)} ms`;
    const lim = t.unit === 'bytes' ? mb(t.limit) : `${fmt(t.limit, 1)} ms`;
    const verdict = t.met === null ? 'n/a' : t.met ? 'met' : `**missed** by ${t.unit === 'bytes' ? mb(t.over_by ?? 0) : `${fmt(t.over_by, 3)} ms`}`;
    L.push(`| ${t.target} | ${lim} | ${val} | ${verdict} |`);
  }
  L.push('', `A headset frame at 90 Hz is ${fmt(TARGETS.frameMs90Hz, 1)} ms.`, '');

  L.push('## Latency of one solve', '');
  L.push(
    '`solve` is the library call in the browser and Node (LRA, flow, FK, plus canonicalisation and building the result), and LRA + flow + FK ' +
      'in the native runtimes. `models` is LRA then flow, back to back on the ONNX sessions alone. Ratios divide by `onnxruntime-native-1t`.',
    '',
  );
  L.push('| backend | solve median ms | solve p95 ms | best ms | × native | models median ms | × native | K=8 poses/s | K=32 poses/s |', '|---|---|---|---|---|---|---|---|---|');
  for (const name of BACKENDS) {
    const b = s.backends[name];
    if (!b.available) {
      L.push(`| ${name} | not available: ${(b as Unavailable).reason} | | | | | | | |`);
      continue;
    }
    const e = b as BackendEntry;
    L.push(
      `| ${name} | ${fmt(e.solve_ms_median, 3)} | ${fmt(e.solve_ms_p95, 3)} | ${fmt(e.solve_ms_min, 3)} | ${fmt(e.ratio_to_native)} | ${fmt(e.models_ms_median, 3)} | ${fmt(e.models_ratio_to_native)} | ` +
        `${e.sample.k8?.poses_per_s ?? '—'} | ${e.sample.k32?.poses_per_s ?? '—'} |`,
    );
  }
  const withOptions = BACKENDS.filter((n) => s.backends[n].available && (s.backends[n] as BackendEntry).options_ms);
  if (withOptions.length > 0) {
    L.push('', 'Post-process options: `solve()` in a 72 Hz stream with `fit: "latent"` (warm-started latent fit), `"ik"`, `"latent+ik"`, or `smooth: true`; median / p95 ms.', '');
    L.push('| backend | fit latent | fit ik | fit latent+ik | smooth |', '|---|---|---|---|---|');
    for (const name of withOptions) {
      const o = (s.backends[name] as BackendEntry).options_ms ?? {};
      const cell = (k: string) => (o[k] ? `${fmt(o[k].median, 3)} / ${fmt(o[k].p95, 3)}` : '—');
      L.push(`| ${name} | ${cell('fit_latent')} | ${cell('fit_ik')} | ${cell('fit_latent_ik')} | ${cell('smooth')} |`);
    }
  }
  const c1t = s.backends['chromium-wasm-1t'];
  if (c1t.available && (c1t as BackendEntry).temporal_solve_median_ms !== undefined) {
    const e = c1t as BackendEntry;
    L.push(
      '',
      `Temporal model (\`public/models/temporal/\`: a 30-frame window at 30 Hz, temporal.onnx once per solve): \`solve()\` streamed over the same frames with 30 Hz timestamps, ` +
        `chromium-wasm-1t median ${fmt(e.temporal_solve_median_ms ?? null, 3)} ms, p95 ${fmt(e.temporal_solve_p95_ms ?? null, 3)} ms (per-frame model: ${fmt(e.solve_ms_median, 3)} ms median).` +
        (e.planted_solve_median_ms !== undefined
          ? ` With planted feet (\`feet: 'plant'\`: the contact estimate, held feet, crouch, leg IK and the floor after the model), the same stream, its calls alternating with the plain ones: ` +
            `median ${fmt(e.planted_solve_median_ms, 3)} ms, p95 ${fmt(e.planted_solve_p95_ms ?? null, 3)} ms.`
          : ''),
    );
  }
  const wg = s.backends['chromium-webgpu'] as UnavailableEntry;
  if (!wg.available && wg.software_adapter) {
    const sw = wg.software_adapter;
    L.push(
      '',
      sw.available
        ? `WebGPU with a software adapter (Chromium launched without \`--disable-gpu\`, adapter ${(sw as { adapter?: string }).adapter ?? '?'}, CPU-emulated, not a GPU): ` +
            `solve median ${fmt((sw as BackendEntry).solve_ms_median, 3)} ms, p95 ${fmt((sw as BackendEntry).solve_ms_p95, 3)} ms (× native ${fmt((sw as BackendEntry).ratio_to_native)}). Says nothing about a real GPU.`
        : `WebGPU with a software adapter was not measured either: ${(sw as Unavailable).reason}.`,
    );
  }
  L.push('', 'Sampling path: `solve({ latent: "sample", samples: K })` (K poses decoded in one flow call, FK for each); poses/s = K / median time.', '');

  L.push('## Where the time goes', '');
  L.push('Each model run and FK timed on its own (median ms; p95 in bench.json). `library overhead` = solve − (models + FK) measured back to back.', '');
  L.push('| backend | LRA | flow generate | flow normalize | FK | models + FK | library overhead | generate B=8 | generate B=32 |', '|---|---|---|---|---|---|---|---|---|');
  for (const name of BACKENDS) {
    const b = s.backends[name];
    if (!b.available) continue;
    const e = b as BackendEntry;
    const p = e.profile_ms;
    const overhead = name.startsWith('chromium') || name.startsWith('node') ? e.solve_ms_median - (p.models_fk?.median ?? Number.NaN) : null;
    L.push(
      `| ${name} | ${fmt(p.lra?.median, 3)} | ${fmt(p.generate?.median, 3)} | ${fmt(p.normalize?.median, 3)} | ${fmt(p.fk?.median, 4)} | ${fmt(p.models_fk?.median, 3)} | ` +
        `${overhead === null ? '—' : fmt(overhead, 3)} | ${fmt(p.generate_k8?.median, 3)} | ${fmt(p.generate_k32?.median, 3)} |`,
    );
  }
  L.push('');
  const c1 = s.backends['chromium-wasm-1t'];
  if (c1.available) {
    const e = c1 as BackendEntry;
    const p = e.profile_ms;
    const total = e.solve_ms_median;
    const share = (x: number | undefined) => (x === undefined ? '—' : `${Math.round((100 * x) / total)} %`);
    L.push(
      `In chromium-wasm-1t a solve of ${fmt(total, 3)} ms splits into LRA ${share(p.lra?.median)}, flow ${share(p.generate?.median)}, FK ${share(p.fk?.median)}, ` +
        `and the rest (library work around the models, tensor creation, promise hops) ${share(total - (p.lra?.median ?? 0) - (p.generate?.median ?? 0) - (p.fk?.median ?? 0))}.`,
      '',
    );
    L.push(
      `Outputs agree across runtimes: the pose decoded from mu for frame 0 differs from native onnxruntime by at most ${e.pose_max_abs_diff_vs_native.toExponential(1)} rad in chromium-wasm-1t.`,
      '',
    );
  }

  L.push('## Warm-up after load', '');
  L.push(
    'Solve latency in each second after the first solve of a fresh page or process (median per window, ms), before any timed run. V8 compiles the ' +
      'onnxruntime WASM to optimised code in the background for a while after it loads; on a small machine that competes with the solves.',
    '',
  );
  L.push('| backend | steady after | medians per second (ms) |', '|---|---|---|');
  for (const name of BACKENDS) {
    const b = s.backends[name];
    if (!b.available || !(b as BackendEntry).settle) continue;
    const st = (b as BackendEntry).settle!;
    const steady = st.steady_after_ms === null ? 'not within the trace' : `${(st.steady_after_ms / 1000).toFixed(0)} s`;
    L.push(`| ${name} | ${steady} | ${st.medians_ms.map((x) => fmt(x, 1)).join(', ')} |`);
  }
  L.push('');

  L.push('## Skinning', '');
  L.push(
    c1.available && (c1 as BackendEntry).skin_ms_median !== null
      ? `${(c1 as BackendEntry).skin_note} (chromium-wasm-1t): median ${fmt((c1 as BackendEntry).skin_ms_median, 3)} ms, p95 ${fmt((c1 as BackendEntry).skin_ms_p95, 3)} ms; ` +
          `vertices only (no normals) ${fmt((c1 as BackendEntry).skin_vertices_only_ms_median, 3)} ms median. Node: ${fmt((s.backends['node-wasm-1t'] as BackendEntry).skin_ms_median ?? null, 3)} ms median.`
      : `Not measured: ${c1.available ? (c1 as BackendEntry).skin_note : 'chromium-wasm-1t did not run'}.`,
    '',
  );

  L.push('## Assets and cold load', '');
  L.push('| file | bytes |', '|---|---|');
  for (const a of s.assets) L.push(`| public/models/${a.name} | ${a.bytes.toLocaleString('en-US')} |`);
  L.push(`| **total** | **${s.assets_bytes.toLocaleString('en-US')}** (${mb(s.assets_bytes)}) |`, '');
  const cold = s.cold_load as ReturnType<typeof coldLoad> | Unavailable;
  if ('available' in cold) {
    L.push(`Cold load not measured: ${cold.reason}.`, '');
  } else {
    L.push(`Cold load of an app's production build: ${cold.what}.`, '');
    L.push('| worker | cache | threads | runs | first solve after navigation (median) | create() | bytes fetched | of which WASM |', '|---|---|---|---|---|---|---|---|');
    for (const [label, g] of [['off', cold.worker_off], ['on', cold.worker_on]] as const) {
      for (const [cache, c] of [['empty', g.empty_cache], ['warm', g.warm_cache], ['warm, private window', g.warm_cache_private]] as const) {
        if (c) L.push(`| ${label} | ${cache} | ${c.num_threads} | ${c.runs} | ${fmt(c.first_solve_at_ms_median, 0)} ms | ${fmt(c.create_ms_median, 0)} ms | ${mb(c.bytes_fetched_median)} | ${mb(c.wasm_bytes_fetched_median)} |`);
      }
    }
    L.push(
      '',
      `The build (\`dist/\`) is ${mb(cold.dist_bytes)}; its WASM: ${Object.entries(cold.wasm_files_in_build).map(([f, b]) => `\`${f}\` ${mb(b)}`).join(', ')} ` +
        "(the WebGPU runtime is left out unless the app asks for it with `flagAvatar({ webgpu: true })`).",
      '',
      `A second \`create()\` in the same page fetched ${cold.repeat_create_bytes === null ? 'n/a' : `${cold.repeat_create_bytes.toLocaleString('en-US')} bytes`} with the worker off and ` +
        `${cold.repeat_create_bytes_worker === null ? 'n/a' : `${cold.repeat_create_bytes_worker.toLocaleString('en-US')} bytes`} with it on (models from the page's copy, the WASM from the Cache API, chunks from the HTTP cache).`,
      '',
    );
    const first = cold.worker_off.empty_cache ?? cold.worker_on.empty_cache;
    if (first) {
      L.push('Largest files an empty-cache load fetched:', '');
      for (const r of first.largest_fetched) L.push(`- \`${r.path}\`: ${mb(r.bytes)}`);
      L.push('');
    }
  }
  L.push('## Soak', '');
  // Reports written before the soak existed have no such section.
  const soak = (s as { soak?: BenchSummary['soak'] }).soak ?? { node: { available: false, reason: 'not run' }, chromium: { available: false, reason: 'not run' } };
  for (const [where, r] of [['Node', soak.node], ['Chromium', soak.chromium]] as const) {
    if ('available' in r) {
      L.push(`- ${where}: not measured (${r.reason}).`);
      continue;
    }
    const heap = r.heap_growth_bytes === null ? 'heap not readable' : `heap ${mb(r.heap_before_bytes ?? 0)} before, ${mb(r.heap_after_bytes ?? 0)} after (${r.heap_growth_bytes >= 0 ? '+' : ''}${(r.heap_growth_bytes / 1e6).toFixed(2)} MB)`;
    L.push(
      `- ${where}: ${r.solves.toLocaleString('en-US')} solves in ${fmt(r.solves_ms / 1000, 0)} s, ${r.solve_errors} errors, ${heap}; ` +
        `${r.hostile_frames.toLocaleString('en-US')} hostile frames: ${r.hostile_solved.toLocaleString('en-US')} solved, ${r.hostile_rejected_typed.toLocaleString('en-US')} rejected with a FlagError, ` +
        `${r.non_finite_outputs} non-finite outputs, ${r.untyped_errors} untyped errors; a valid frame afterwards ${r.healthy_after ? 'solved correctly' : 'FAILED'}.`,
    );
  }
  L.push('');

  const cn = s.cold_load_node as { available?: false; first_solve_at_ms?: number; create_ms?: number; first_solve_ms?: number };
  if (cn.available !== false) {
    L.push(
      `Node (fresh process, files from disk): the first solve returns ${fmt(cn.first_solve_at_ms, 0)} ms after process start ` +
        `(FlagAvatar.create ${fmt(cn.create_ms, 0)} ms, first solve ${fmt(cn.first_solve_ms, 1)} ms).`,
      '',
    );
  }

  L.push('## Quantised variants', '');
  L.push(
    'Built by bench/native.py into `.cache/bench/quant/` (ignored, not shipped) from the shipped models with their float16-stored weights widened back to float32 ' +
      '(the shipped files already store the weight matrices as float16 and compute in float32; "fp32" below is them): ' +
      'int8 = onnxruntime.quantization.quantize_dynamic (QInt8 weights) after ' +
      'rewriting Gemm as MatMul + Add (dynamic quantisation covers MatMul only); fp16 = onnxruntime.transformers.float16 (float16 arithmetic) with float32 inputs and outputs kept.',
    '',
  );
  L.push('| variant | bytes (3 models) | native models median ms | native solve median ms | max abs pose diff vs fp32 (rad) | mean abs (rad) | mean joint diff (mm) | val MPJPE fp32 → variant (mm) |', '|---|---|---|---|---|---|---|---|');
  for (const [name, q] of Object.entries(s.quantized)) {
    if ((q as Unavailable).available === false) {
      L.push(`| ${name} | not available: ${(q as Unavailable).reason} | | | | | | |`);
      continue;
    }
    const v = q as QuantRaw;
    const bytes = Object.values(v.files).reduce((a, f) => a + f.bytes, 0);
    const val = v.accuracy.val_mpjpe_mm;
    L.push(
      `| ${name} | ${bytes.toLocaleString('en-US')} | ${fmt(v.native_ops.models?.median, 3)} | ${fmt(v.native_ops.solve?.median, 3)} | ${v.accuracy.pose_max_abs_diff_rad.toExponential(2)} | ` +
        `${v.accuracy.pose_mean_abs_diff_rad.toExponential(2)} | ${fmt(v.accuracy.joint_mean_diff_mm, 3)} | ${val ? `${fmt(val.fp32, 1)} → ${fmt(val.variant, 1)} (${val.difference >= 0 ? '+' : ''}${fmt(val.difference, 2)}) on ${val.frames} frames` : 'no validation split built'} |`,
    );
  }
  const qw = s.quantized_wasm as Record<string, { models_ms_median: number; fp32_models_ms_median: number; pose_max_abs_diff_vs_fp32: number }>;
  for (const [name, q] of Object.entries(qw)) {
    L.push('', `int8 in ${name}: models ${fmt(q.models_ms_median, 3)} ms median vs fp32 ${fmt(q.fp32_models_ms_median, 3)} ms; max abs pose diff vs fp32 ${q.pose_max_abs_diff_vs_fp32.toExponential(2)} rad.`);
  }
  L.push('');

  const room = (s as { room?: Record<string, unknown> }).room;
  if (room) L.push(...roomMarkdown(room));

  L.push('## Running it', '');
  L.push(
    '`npm run bench` (a few minutes; not part of `npm test`) rewrites this file and bench.json. `npm run bench -- --quick` is a smoke run with few ' +
      'iterations that writes to `.cache/bench/quick/`; `--out-dir DIR` writes the report elsewhere; `--only cold,soak` measures just the cold load and the soak ' +
      'and updates them in the existing report; `--only temporal` does the same for the temporal model\'s streamed solve, without and with planted feet, in chromium-wasm-1t (on the last full ' +
      'run\'s inputs); `--only room` times N avatars per frame through AvatarRoom (both WASM backends). Intermediate files (inputs, per-runtime results, quantised models, built pages, the consumer app) go to `.cache/`.',
    '',
  );
  L.push('## How it is measured', '');
  L.push(
    `- After the first solve, each page or process keeps solving for ${(s.timing.settle_ms / 1000).toFixed(0)} s (the warm-up trace above) before anything is timed. ` +
      `Every timed call takes the next of the fixed input frames; warm-up calls are discarded (at least ${s.timing.warmup} and at least ${s.timing.warmup_ms} ms of them), ` +
      `then ${s.timing.iterations} calls are timed one by one (${s.timing.sample_iterations} for the sampling path). ${s.timing.statistic}.`,
    '- Browser: the bench page is a production vite build served by `vite preview` with COOP/COEP (crossOriginIsolated), one fresh page per backend, ' +
      'onnxruntime-web as the library imports it. Node: onnxruntime-web\'s Node build. Native: `export/.venv/bin/python bench/native.py`.',
    '- WebGPU is probed with the same launch flags the e2e tests use; when it is not offered, the reason is reported instead of figures.',
    '- The library runs in-thread (`worker: false`) so the numbers are compute, not message passing.',
    '',
  );
  return `${L.join('\n')}\n`;
}

function roomMarkdown(room: Record<string, unknown>): string[] {
  const L: string[] = ['## Many avatars per frame (room)', ''];
  L.push(
    `From \`npm run bench -- --only room\` on ${String(room.generated).slice(0, 16).replace('T', ' ')} UTC. ${String(room.what)}. ` +
      `A tracker frame is at most ${String(room.bytes_per_frame)} bytes on the wire (${String(room.bytes_per_frame_sent)} as sent here); see [room.md](room.md).`,
    '',
  );
  const backends = Object.entries(room).filter(([, v]) => typeof v === 'object' && v !== null && ('num_threads' in v || 'available' in v));
  const counts = [...new Set(backends.flatMap(([, v]) => Object.keys(v as object).filter((k) => /^\d+$/.test(k))))].sort((a, b) => Number(a) - Number(b));
  L.push(`| backend | ${counts.map((n) => `${n} avatars: median / p95 ms`).join(' | ')} |`, `|---|${counts.map(() => '---').join('|')}|`);
  for (const [name, v] of backends) {
    const e = v as Record<string, { frame_ms_median: number; frame_ms_p95: number } | number | boolean | string>;
    if (e.available === false) {
      L.push(`| ${name} | not available: ${String(e.reason)} |`);
      continue;
    }
    const cells = counts.map((n) => {
      const c = e[n] as { frame_ms_median: number; frame_ms_p95: number } | undefined;
      return c ? `${fmt(c.frame_ms_median, 2)} / ${fmt(c.frame_ms_p95, 2)}` : '';
    });
    L.push(`| ${name} (${String(e.num_threads)} thread${e.num_threads === 1 ? '' : 's'}) | ${cells.join(' | ')} |`);
  }
  const bw = room.bandwidth_per_user_kbit_s as Record<string, { receive: number; send_to_relay: number }> | undefined;
  if (bw) {
    L.push('', `Payload per user at ${String(room.send_hz)} Hz, everyone sending to everyone through a relay (kbit/s): ` +
      Object.entries(bw).map(([n, b]) => `${n} users: receive ${fmt(b.receive, 0)}, send ${fmt(b.send_to_relay, 0)}`).join('; ') + '.');
  }
  L.push('');
  return L;
}
