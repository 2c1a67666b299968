// The LRA's per-dimension sigma from its log: clamped so exp() stays finite whatever the model says.
export function sigmaFromLog(logSigma: number): number {
  return Math.exp(Math.min(Math.max(logSigma, -12), 4));
}
