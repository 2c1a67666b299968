// erf(x) = 2/sqrt(pi) * exp(-x^2) * sum_n 2^n x^(2n+1) / (1*3*...*(2n+1)): every term positive, so
// double precision holds to ~1e-15 where float32 can tell erf from +-1 (|x| < 4; erfc(4) = 1.5e-8).
const TWO_OVER_SQRT_PI = 2 / Math.sqrt(Math.PI);

export function erf(x: number): number {
  const a = Math.abs(x);
  if (a >= 4) return x > 0 ? 1 : x < 0 ? -1 : x;
  if (a !== a) return NaN;
  const x2 = a * a;
  let term = a;
  let sum = a;
  for (let n = 0; n < 200; n++) {
    term *= (2 * x2) / (2 * n + 3);
    sum += term;
    if (term < 1e-17 * sum) break;
  }
  const r = TWO_OVER_SQRT_PI * Math.exp(-x2) * sum;
  return x < 0 ? -r : r;
}
