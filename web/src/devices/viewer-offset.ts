// Where the head joint sits relative to the WebXR viewer. The viewer space is between the eyes; the model's
// head joint is inside the head, lower and behind them. Taking one for the other puts the whole body
// about 9 cm forward and 4 cm up (export/flag_avatar/device measures it on the shipped body's mesh).
import type { DeviceOffset } from '../input/index.js';

/** The head joint in viewer coordinates (WebXR: -Z forward, +Y up) for the shipped body at betas 0, m. */
export const VIEWER_TO_HEAD: readonly [number, number, number] = [0, -0.0411, 0.0812];
/** The standing height of that body, m: the offset scales with a person's height over it. */
export const VIEWER_REFERENCE_HEIGHT = 1.6972;

/**
 * The default viewer-to-head-joint offset for a standing height (m; default the shipped body's), as a
 * DeviceOffset for XrTracking or create({ input: { offsets: { head } } }). Within 5 mm of the eyes of
 * the shipped body's shapes from 1.49 to 1.90 m.
 */
export function viewerOffset(height: number = VIEWER_REFERENCE_HEIGHT): DeviceOffset {
  const s = height / VIEWER_REFERENCE_HEIGHT;
  return { position: [VIEWER_TO_HEAD[0] * s, VIEWER_TO_HEAD[1] * s, VIEWER_TO_HEAD[2] * s], quaternion: [0, 0, 0, 1] };
}
