export { fitLatent, LATENT_FIT_DEFAULTS, LATENT_FIT_PRIORS, MAX_FIT_ITERATIONS, MAX_JACOBIAN_REUSE } from './latent-fit.js';
export type { LatentFitOptions, LatentFitPrior, LatentFitResult, LatentFitWarmStart, FitFrame, BatchDecode } from './latent-fit.js';
export { observationResidual, RESIDUAL_ROWS } from './objective.js';
export type { ObjectiveWeights } from './objective.js';
