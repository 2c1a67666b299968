export { GRIP_GEOMETRY, GENERIC_PROFILE, WRIST_JOINT_OFFSET, gripOffset } from './profiles.js';
export type { Handedness, GripGeometry } from './profiles.js';
export { selectHandOffset } from './select.js';
export type { HandSpace, DeviceOffsetOverrides, SelectedOffset } from './select.js';
export { XrTracking, applyOffset } from './xr-tracking.js';
export type { RigidPose, XrTrackingOptions, XrTrackingFrame, XrHandSource, XrFrameLike, XrFramePose, XrInputSourceLike } from './xr-tracking.js';
export { VIEWER_TO_HEAD, VIEWER_REFERENCE_HEIGHT, viewerOffset } from './viewer-offset.js';
export { HeightCalibration, MAX_HEIGHT_BETA, betasForHeight, heightForHead, heightForViewer, heightRange, STANDING_EYE_RISE, STANDING_EYE_RISES } from './height-calibration.js';
export type { HeightCalibrationOptions, HeightEstimate } from './height-calibration.js';
