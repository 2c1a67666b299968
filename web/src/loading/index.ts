export { resolveAsset, fetchBytes, parseJson, sha256Hex } from './fetch.js';
export type { UrlLike } from './fetch.js';
export { fetchOnce, forgetFetched } from './fetch-once.js';
export { parseManifest, parseContactsSpec, loadManifest, fetchVerified, MANIFEST_FORMAT, MODEL_VERSION_PREFIX, ONNX_OPSET } from './manifest.js';
export type { ManifestFile, Manifest, ContactsSpec } from './manifest.js';
export { MODEL_SETS, MODEL_FOLDERS, isModelSet, modelSetList } from './model-sets.js';
export type { ModelSet } from './model-sets.js';
