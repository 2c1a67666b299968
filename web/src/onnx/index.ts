// ONNX models run in TypeScript: the protobuf reader, the model decoder and a session that runs the
// operators the library's exported graphs use.
export { JsSession, type SessionTensor, type ValueMetadata } from './session.js';
export { decodeModel, type Attribute, type GraphDef, type ModelDef, type NodeDef, type ValueInfo } from './model.js';
export type { DType, Tensor } from './tensor.js';
