export { backendOf, loadRuntime, prepareRuntime, FlagModels } from './flag-models.js';
export type { InferenceBackend, RuntimeOptions, ModelBytes, ModelUrls, Condition } from './flag-models.js';
export { withCachedWasm, WASM_CACHE_PREFIX } from './wasm-cache.js';
export { batchBuffers, OOD_FLAGS, OOD_LIMITS, MAX_SAMPLES, Engine } from './engine.js';
export type { LatentMode, SolveRequest, FitWarmStart, LikelihoodRequest, OodFlag, SolveBatch } from './engine.js';
