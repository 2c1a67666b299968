// Every operator the engine implements, by ONNX op_type (default domain).
import { BINARY, Cast, UNARY, Where } from './elementwise.js';
import type { Builder } from './kernel.js';
import { LINALG } from './linalg.js';
import { NORMALIZATION } from './normalization.js';
import { SHAPE } from './shape.js';

export const OPERATORS: ReadonlyMap<string, Builder> = new Map(Object.entries({ ...UNARY, ...BINARY, Cast, Where, ...SHAPE, ...LINALG, ...NORMALIZATION }));

export type { BuildContext, Builder, Kernel, Outputs } from './kernel.js';
