// Page side of the worker: a Runner whose calls become messages. Replies are matched by id.
import type { LikelihoodRequest, ModelBytes, ModelUrls, RuntimeOptions, SolveBatch, SolveRequest } from '../runtime/index.js';
import { deserializeError, FlagDisposedError, FlagError, FlagWorkerError } from '../errors/index.js';
import type { SkeletonData } from '../body/kinematics.js';
import type { FromWorker, Runner, ToWorker } from './protocol.js';
import { type TemporalSpec, windowBuffers } from '../temporal/index.js';

/** The part of the Worker interface used here (lets tests pass a fake). */
export interface WorkerLike {
  postMessage(message: ToWorker, transfer?: Transferable[]): void;
  addEventListener(type: 'message', listener: (ev: MessageEvent<FromWorker>) => void): void;
  addEventListener(type: 'error', listener: (ev: ErrorEvent) => void): void;
  terminate(): void;
}

/** How long a waiting call may go without a word from the worker (replies and 'busy' heartbeats), ms. */
export const DEFAULT_WORKER_TIMEOUT_MS = 15_000;

type Pending = { resolve: (m: FromWorker & { type: 'ok' }) => void; reject: (e: unknown) => void };

export class WorkerRunner implements Runner {
  private nextId = 1;
  private readonly pending = new Map<number, Pending>();
  private dead: Error | null = null;
  /** WASM threads the worker's onnxruntime-web runs with. */
  numThreads = 1;
  // Watchdog over calls after init (create()'s deadline covers init): a worker that says nothing for
  // replyTimeoutMs while a call waits is taken for dead. A killed worker fires no event at all.
  private watching = false;
  private watchdog: ReturnType<typeof setTimeout> | undefined;

  private constructor(
    private readonly worker: WorkerLike,
    private readonly replyTimeoutMs: number,
  ) {
    worker.addEventListener('message', (ev: MessageEvent<FromWorker>) => {
      const m = ev.data;
      const p = m.type === 'busy' ? undefined : this.pending.get(m.id);
      if (m.type !== 'busy') this.pending.delete(m.id);
      // Any word restarts the wait (a heartbeat included); with nothing left pending there is none.
      this.rearm();
      if (!p || m.type === 'busy') return;
      if (m.type === 'ok') p.resolve(m);
      else p.reject(deserializeError(m.error));
    });
    worker.addEventListener('error', (ev: ErrorEvent) => {
      // An uncaught error or a failed module load: nothing in flight will ever be answered.
      this.fail(new FlagWorkerError('crashed', ev.message || 'script error'));
    });
  }

  private rearm(): void {
    clearTimeout(this.watchdog);
    if (!this.watching || this.pending.size === 0 || !Number.isFinite(this.replyTimeoutMs)) return;
    this.watchdog = setTimeout(() => {
      const ms = this.replyTimeoutMs;
      this.fail(new FlagWorkerError('unresponsive', `no word from it for ${ms} ms with a call waiting (was it killed?); dispose this avatar and create a new one`));
    }, this.replyTimeoutMs);
  }

  /** Wraps a worker; `preload()` may start its runtime at once, `init()` then opens the models. */
  static open(worker: WorkerLike, replyTimeoutMs = DEFAULT_WORKER_TIMEOUT_MS): WorkerRunner {
    return new WorkerRunner(worker, replyTimeoutMs);
  }

  /**
   * Starts onnxruntime-web in the worker. Its outcome needs no handling here: the worker's init waits
   * for the same start and answers with its error, if any.
   */
  preload(runtime: RuntimeOptions): void {
    this.call({ type: 'preload', id: 0, runtime }).catch(() => undefined);
  }

  /** Opens the models in the worker; on failure (or `signal`'s abort) the worker is terminated. */
  async init(models: ModelBytes, urls: ModelUrls, runtime: RuntimeOptions, skeleton: SkeletonData, signal?: AbortSignal, temporal: TemporalSpec | null = null): Promise<void> {
    // Aborting (create()'s timeout) ends the worker and rejects the init with the abort reason.
    const onAbort = (): void => this.fail(signal?.reason instanceof Error ? signal.reason : new FlagError('worker start aborted'));
    try {
      if (signal?.aborted) onAbort();
      signal?.addEventListener('abort', onAbort);
      // Model bytes are transferred, not copied: the page has no further use for them.
      const buffers = [models.lra, models.generate, models.normalize, models.temporal].flatMap((m) => (m ? [m.buffer] : [])) as ArrayBuffer[];
      const reply = await this.call({ type: 'init', id: 0, models, urls, runtime, skeleton, temporal }, buffers);
      this.numThreads = reply.numThreads ?? 1;
      this.watching = true;
    } catch (e) {
      this.worker.terminate();
      throw e;
    } finally {
      signal?.removeEventListener('abort', onAbort);
    }
  }

  /** Ends the worker without a word to it (create() failed before the models were opened). */
  abandon(): void {
    if (!this.dead) this.fail(new FlagDisposedError());
  }

  private call(msg: ToWorker, transfer: Transferable[] = []): Promise<FromWorker & { type: 'ok' }> {
    if (this.dead) return Promise.reject(this.dead);
    const id = this.nextId++;
    return new Promise((resolve, reject) => {
      this.pending.set(id, { resolve, reject });
      if (this.pending.size === 1) this.rearm();
      this.worker.postMessage({ ...msg, id }, transfer);
    });
  }

  private fail(err: Error): void {
    clearTimeout(this.watchdog);
    this.dead = err;
    for (const p of this.pending.values()) p.reject(err);
    this.pending.clear();
    this.worker.terminate();
  }

  async solve(request: SolveRequest): Promise<SolveBatch> {
    const reply = await this.call({ type: 'solve', id: 0, request }, [request.frames.buffer, request.betas.buffer, ...windowBuffers(request.window)] as ArrayBuffer[]);
    if (!reply.batch) throw new FlagError('worker answered a solve without a result');
    return reply.batch;
  }

  async logLikelihood(request: LikelihoodRequest): Promise<Float64Array> {
    // The request is built for this call alone: its arrays can move rather than be copied.
    const reply = await this.call({ type: 'logLikelihood', id: 0, request }, [request.frames.buffer, request.betas.buffer, request.poses.buffer, ...windowBuffers(request.window)] as ArrayBuffer[]);
    if (!reply.logLikelihood) throw new FlagError('worker answered a likelihood request without a result');
    return reply.logLikelihood;
  }

  async release(): Promise<void> {
    if (this.dead) return;
    try {
      await this.call({ type: 'dispose', id: 0 });
    } finally {
      this.fail(new FlagDisposedError());
    }
  }
}
