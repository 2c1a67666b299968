// Temporal models: a window of the last T frames of tracking, per avatar, as temporal.onnx reads it.
export { MAX_FEATURES, MAX_RATE, MAX_WINDOW, parseTemporalSpec, TEMPORAL_FILE } from './spec.js';
export type { TemporalSpec } from './spec.js';
export { allocateWindow, coldWindows, SLOT_SIZE, TRACKED_THRESHOLD, validSlots, windowBuffers, writeColdWindow, writeSlot } from './window.js';
export type { TemporalWindow } from './window.js';
export { MAX_HISTORY_SAMPLES, TIME_EPSILON_MS, TrackingHistory } from './tracking-history.js';
export type { HistoryRestart, TemporalReport, TrackingHistoryOptions } from './tracking-history.js';
