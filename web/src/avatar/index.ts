// What the package exports of the avatar; the stream state, the option checks and the steps after the
// models stay inside the folder.
export { defaultModelBaseUrl, MODEL_FILES, BODY_FILES, BODY_MAJOR, MAX_ABS_BETA, FlagAvatar } from './flag-avatar.js';
export type { CreateOptions, SolveOptions, SolveBatchOptions, PoseSolution, OodReport, SolvedPose, SolveResult, LikelihoodOptions, ModelChoice } from './flag-avatar.js';
export { FlagBody } from './flag-body.js';
export type { BodyPoseInput } from './flag-body.js';
export { FIT_MODES, FEET_MODES } from './post-options.js';
export type { FitMode, FeetMode, FeetCreateOptions, PostSolveOptions, PostCreateOptions } from './post-options.js';
export type { FitReport } from './post-model.js';
export { StreamHistory } from './stream-history.js';
export type { StreamHistoryOptions } from './stream-history.js';
