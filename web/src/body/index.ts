export { BodyModel, BodyState } from './model.js';
export type { ForwardOptions, HeightMapping, LoadOptions } from './model.js';
export { BodyAssetError, BodyInputError } from './errors.js';
export { readBodyAsset, BODY_FORMAT_VERSION } from './format.js';
export { halfToFloat } from '../math/half.js';
export type { BodyAssetData, BodyHeader, BodyArrayEntry } from './format.js';
export { JOINT_NAMES, JOINT_PARENTS, BODY_NUM_JOINTS, BODY_NUM_BETAS, BODY_POSE_SIZE, OBSERVED_JOINTS } from './skeleton.js';
export type { JointName } from './skeleton.js';
