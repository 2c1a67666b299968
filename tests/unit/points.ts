// Points in the flat [x0, y0, z0, x1, ...] arrays the body and solve() return, for the unit tests.

/** Joint j of a flat xyz array. */
export const jointAt = (joints: ArrayLike<number>, j: number): number[] => [joints[j * 3], joints[j * 3 + 1], joints[j * 3 + 2]];

/** Euclidean distance between two 3-vectors. */
export const distance = (a: ArrayLike<number>, b: ArrayLike<number>): number => Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
