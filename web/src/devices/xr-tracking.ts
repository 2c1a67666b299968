// The WebXR adapter: one XRFrame's viewer and hands as a TrackingInput, the viewer moved to the head joint
// (viewer-offset.ts) and each hand's device offset (controller grip or hand-tracking wrist) chosen from its
// input profiles and applied. Typed
// structurally so the library needs no WebXR type package.
import { describe, FlagInputError } from '../errors/index.js';
import { type DeviceOffset, readQuaternion, readVec3, type TrackingInput } from '../input/index.js';
import { matrixToQuaternion } from '../math/rotations.js';
import { quatMultiply, quatRotate } from '../math/quat.js';
import type { Handedness } from './profiles.js';
import { type DeviceOffsetOverrides, type HandSpace, selectHandOffset } from './select.js';
import { VIEWER_REFERENCE_HEIGHT, viewerOffset } from './viewer-offset.js';

interface XrVec { readonly x: number; readonly y: number; readonly z: number }
interface XrQuat extends XrVec { readonly w: number }
/** What is read of an XRPose. */
export interface XrFramePose {
  readonly transform: { readonly position: XrVec; readonly orientation: XrQuat };
}
/** What is read of an XRInputSource. */
export interface XrInputSourceLike {
  readonly handedness: string;
  readonly profiles: readonly string[];
  readonly gripSpace?: unknown;
  readonly hand?: { get(joint: 'wrist'): unknown } | null;
}
/** What is used of an XRFrame. */
export interface XrFrameLike {
  readonly predictedDisplayTime?: number;
  getViewerPose(space: never): XrFramePose | null | undefined;
  getPose(space: never, base: never): XrFramePose | null | undefined;
  getJointPose?(joint: never, base: never): XrFramePose | null | undefined;
}

export interface XrTrackingOptions {
  /** Offsets per profile id (or 'wrist' for hand tracking), replacing the built-in table's. */
  readonly offsets?: DeviceOffsetOverrides;
  /**
   * Viewer-to-head-joint offset in viewer coordinates: the head joint is below and behind the eyes.
   * Default: viewerOffset(height), the shipped body's scaled with `height`. null: the viewer is taken as
   * the head joint.
   */
  readonly viewerOffset?: DeviceOffset | null;
  /** The wearer's standing height (m), which scales the default viewer offset (see HeightCalibration). Default the shipped body's, 1.70 m. */
  readonly height?: number;
  /** Use a hand-tracking wrist joint over a controller grip when both exist. Default true. */
  readonly preferHandTracking?: boolean;
}

/** Where a hand came from this frame. */
export interface XrHandSource {
  readonly space: HandSpace;
  /** The profile whose offset was applied (see SelectedOffset.profile). */
  readonly profile: string | null;
}

/** A pose as plain arrays: position (m) and quaternion (x, y, z, w). */
export interface RigidPose {
  readonly position: [number, number, number];
  readonly quaternion: [number, number, number, number];
}

export interface XrTrackingFrame {
  /** Ready for FlagAvatar.solve() with the default 'webxr' input convention (the head is the head joint, the viewer offset applied); a lost hand is null. */
  readonly input: TrackingInput & { readonly head: RigidPose; readonly leftHand: RigidPose | null; readonly rightHand: RigidPose | null };
  /** The viewer pose as WebXR gave it (between the eyes), e.g. for HeightCalibration. */
  readonly viewer: RigidPose;
  /** `XRFrame.predictedDisplayTime`, or performance.now() where the frame has none, ms. */
  readonly time: number;
  readonly sources: { readonly left: XrHandSource | null; readonly right: XrHandSource | null };
}

type Pose = RigidPose;

export class XrTracking {
  private readonly overrides: DeviceOffsetOverrides;
  private readonly preferHands: boolean;
  private readonly customViewer: DeviceOffset | null | undefined;
  private viewer: DeviceOffset | null;
  private standing = VIEWER_REFERENCE_HEIGHT;

  constructor(options: XrTrackingOptions = {}) {
    if (typeof options !== 'object' || options === null) throw new FlagInputError('options', `expected an object, got ${describe(options)}`);
    this.overrides = validateOverrides(options.offsets ?? {});
    this.preferHands = options.preferHandTracking ?? true;
    const v = options.viewerOffset;
    if (v !== undefined && v !== null) validateOffset(v, 'options.viewerOffset');
    this.customViewer = v;
    this.viewer = v === undefined ? viewerOffset() : v;
    if (options.height !== undefined) this.setHeight(options.height, 'options.height');
  }

  /** The standing height (m) the default viewer offset scales with, e.g. a HeightCalibration's. */
  get height(): number {
    return this.standing;
  }

  /** Sets the standing height (m) the default viewer offset scales with; a custom offset stays as given. */
  setHeight(height: number, field = 'height'): void {
    if (typeof height !== 'number' || !(height > 0.5 && height < 2.5)) throw new FlagInputError(field, `expected a standing height in metres (0.5, 2.5), got ${describe(height)}`);
    this.standing = height;
    if (this.customViewer === undefined) this.viewer = viewerOffset(height);
  }

  /** Reads `frame` in `referenceSpace` (e.g. 'local-floor'); null while the viewer pose is unknown. */
  read(frame: XrFrameLike, referenceSpace: unknown, inputSources: Iterable<XrInputSourceLike>): XrTrackingFrame | null {
    const viewer = frame.getViewerPose(referenceSpace as never);
    if (!viewer) return null;
    const hands: Record<Handedness, Pose | null> = { left: null, right: null };
    const sources: Record<Handedness, XrHandSource | null> = { left: null, right: null };
    for (const source of inputSources) {
      const hand = source.handedness;
      if (hand !== 'left' && hand !== 'right') continue;
      const read = this.readHand(frame, source, hand, referenceSpace);
      if (!read) continue;
      hands[hand] = read.pose;
      sources[hand] = read.source;
    }
    const time = typeof frame.predictedDisplayTime === 'number' ? frame.predictedDisplayTime : performance.now();
    const view = toPose(viewer);
    return {
      input: { head: this.viewer ? applyOffset(view, this.viewer) : view, leftHand: hands.left, rightHand: hands.right },
      viewer: view,
      time,
      sources,
    };
  }

  private readHand(frame: XrFrameLike, source: XrInputSourceLike, hand: Handedness, ref: unknown): { pose: Pose; source: XrHandSource } | null {
    const order: HandSpace[] = this.preferHands ? ['wrist', 'grip'] : ['grip', 'wrist'];
    for (const space of order) {
      let pose: XrFramePose | null | undefined = null;
      if (space === 'wrist') {
        const joint = source.hand?.get('wrist');
        if (joint && frame.getJointPose) pose = frame.getJointPose(joint as never, ref as never);
      } else if (source.gripSpace) {
        pose = frame.getPose(source.gripSpace as never, ref as never);
      }
      if (!pose) continue;
      const sel = selectHandOffset(source.profiles ?? [], hand, space, this.overrides);
      return { pose: applyOffset(toPose(pose), sel.offset), source: { space, profile: sel.profile } };
    }
    return null;
  }
}

/** device * offset. */
export function applyOffset(device: Pose, offset: DeviceOffset): Pose {
  const op = offset.position ? vec(offset.position) : [0, 0, 0];
  const oq = offset.quaternion ? quat(offset.quaternion) : [0, 0, 0, 1];
  const d = [0, 0, 0];
  quatRotate(device.quaternion, 0, op, 0, d, 0);
  const q: [number, number, number, number] = [0, 0, 0, 1];
  quatMultiply(device.quaternion, 0, oq, 0, q, 0);
  return { position: [device.position[0] + d[0], device.position[1] + d[1], device.position[2] + d[2]], quaternion: q };
}

function toPose(p: XrFramePose): Pose {
  const { position: t, orientation: o } = p.transform;
  return { position: [t.x, t.y, t.z], quaternion: [o.x, o.y, o.z, o.w] };
}

function vec(v: NonNullable<DeviceOffset['position']>): number[] {
  const out = new Float64Array(3);
  readVec3(v, 'offset.position', out, 10);
  return Array.from(out);
}

function quat(q: NonNullable<DeviceOffset['quaternion']>): number[] {
  const m = new Float64Array(9), out = new Float64Array(4);
  readQuaternion(q, 'offset.quaternion', m);
  matrixToQuaternion(m, 0, out, 0);
  return Array.from(out);
}

function validateOffset(off: unknown, field: string): void {
  if (typeof off !== 'object' || off === null) throw new FlagInputError(field, `expected { position?, quaternion? }, got ${describe(off)}`);
  const r = off as DeviceOffset;
  if (r.position !== undefined) readVec3(r.position, `${field}.position`, new Float64Array(3), 10);
  if (r.quaternion !== undefined) readQuaternion(r.quaternion, `${field}.quaternion`, new Float64Array(9));
}

function validateOverrides(o: DeviceOffsetOverrides): DeviceOffsetOverrides {
  if (typeof o !== 'object' || o === null) throw new FlagInputError('options.offsets', `expected an object keyed by profile id, got ${describe(o)}`);
  for (const [id, entry] of Object.entries(o)) {
    const field = `options.offsets[${JSON.stringify(id)}]`;
    if (typeof entry !== 'object' || entry === null) throw new FlagInputError(field, `expected an offset or { left, right }, got ${describe(entry)}`);
    const e = entry as Record<string, unknown>;
    if (e.left !== undefined || e.right !== undefined) {
      if (e.left !== undefined) validateOffset(e.left, `${field}.left`);
      if (e.right !== undefined) validateOffset(e.right, `${field}.right`);
    } else validateOffset(entry, field);
  }
  return o;
}
