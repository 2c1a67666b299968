import * as THREE from 'three';
import type { PresetName } from './panel.js';
import type { TrackerName, TrackerPose } from './targets.js';

/** Joint indices the presets are built from (SMPL order). */
export const J = { pelvis: 0, leftKnee: 4, neck: 12, head: 15, leftShoulder: 16, rightShoulder: 17, leftWrist: 20, rightWrist: 21 } as const;

/**
 * Device-from-joint rotations of the library's 'webxr' input convention (docs/api.md): the headset looks
 * along -Z while the face looks along the body's +Z; a wrist joint space points its -Z to the fingers,
 * which lie along the body's +X (left hand) or -X (right hand) in the T-pose.
 */
const DEVICE_FROM_JOINT: Record<TrackerName, THREE.Quaternion> = {
  head: new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 1, 0), Math.PI),
  leftHand: new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 1, 0), Math.PI / 2),
  rightHand: new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 1, 0), -Math.PI / 2),
};

/** A device pose for a body joint with global rotation `joint`: device = joint * (device-from-joint)^-1. */
export function deviceFromJoint(name: TrackerName, position: THREE.Vector3, joint: THREE.Quaternion): TrackerPose {
  const q = joint.clone().multiply(DEVICE_FROM_JOINT[name].clone().invert());
  return { position: [position.x, position.y, position.z], quaternion: [q.x, q.y, q.z, q.w] };
}

const X = new THREE.Vector3(1, 0, 0);
const Y = new THREE.Vector3(0, 1, 0);
const Z = new THREE.Vector3(0, 0, 1);
const rot = (axis: THREE.Vector3, deg: number): THREE.Quaternion => new THREE.Quaternion().setFromAxisAngle(axis, THREE.MathUtils.degToRad(deg));

/**
 * Tracker poses for a named preset, built from the rest skeleton (`rest`: 22*3 joint positions, T-pose,
 * feet on the floor, facing +Z) so they fit any body height. The body stands at `origin` facing +Z.
 */
export function presetPoses(name: PresetName, rest: ArrayLike<number>, origin = new THREE.Vector3()): Record<TrackerName, TrackerPose> {
  const at = (j: number): THREE.Vector3 => new THREE.Vector3(rest[j * 3], rest[j * 3 + 1], rest[j * 3 + 2]).add(origin);
  const head = at(J.head);
  const lw = at(J.leftWrist);
  const rw = at(J.rightWrist);
  const ls = at(J.leftShoulder);
  const rs = at(J.rightShoulder);
  const pelvis = at(J.pelvis);
  const knee = at(J.leftKnee);
  const arm = ls.distanceTo(lw);
  const make = (
    h: THREE.Vector3, hq: THREE.Quaternion,
    l: THREE.Vector3, lq: THREE.Quaternion,
    r: THREE.Vector3, rq: THREE.Quaternion,
  ): Record<TrackerName, TrackerPose> => ({
    head: deviceFromJoint('head', h, hq),
    leftHand: deviceFromJoint('leftHand', l, lq),
    rightHand: deviceFromJoint('rightHand', r, rq),
  });
  const id = new THREE.Quaternion();
  switch (name) {
    case 'tpose':
      return make(head, id, lw, id, rw, id);
    case 'reachUp': {
      // Arms straight up, slightly in front; fingers (+X left, -X right at rest) turned to point up.
      const l = ls.clone().add(new THREE.Vector3(0.05, arm * 0.95, 0.08));
      const r = rs.clone().add(new THREE.Vector3(-0.05, arm * 0.95, 0.08));
      return make(head.clone().add(new THREE.Vector3(0, 0.01, -0.02)), rot(X, -20), l, rot(Z, 90), r, rot(Z, -90));
    }
    case 'handsOnHips': {
      const y = pelvis.y + 0.06;
      const half = Math.abs(ls.x - rs.x) * 0.5 + 0.02;
      const l = new THREE.Vector3(pelvis.x + half, y, pelvis.z + 0.02);
      const r = new THREE.Vector3(pelvis.x - half, y, pelvis.z + 0.02);
      // Fingers down and forward, palms on the hips.
      return make(head, id, l, rot(Z, -70).multiply(rot(Y, -30)), r, rot(Z, 70).multiply(rot(Y, 30)));
    }
    case 'reachDown': {
      // Bend forward: head lower and ahead, looking down; hands in front of the knees. The head drops by
      // 0.6 of its height above the pelvis (88 % of the reach checked in tests/unit/presets.test.ts);
      // at 0.45 the hands were at the very edge of the body's reach (99.8 %).
      const h = head.clone().add(new THREE.Vector3(0, -(head.y - pelvis.y) * 0.6, 0.32));
      const l = new THREE.Vector3(pelvis.x + 0.18, knee.y + 0.02, pelvis.z + 0.42);
      const r = new THREE.Vector3(pelvis.x - 0.18, knee.y + 0.02, pelvis.z + 0.42);
      return make(h, rot(X, 55), l, rot(Z, -80), r, rot(Z, 80));
    }
    case 'wave': {
      // Right hand raised beside the head, palm forward; left arm relaxed at the side.
      const r = rs.clone().add(new THREE.Vector3(-arm * 0.35, arm * 0.7, 0.1));
      const l = new THREE.Vector3(ls.x + 0.05, pelvis.y - 0.05, ls.z + 0.03);
      return make(head, rot(Y, -10), l, rot(Z, -85), r, rot(Z, -80).multiply(rot(X, -90)));
    }
  }
}
