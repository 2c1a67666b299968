"""Device-realistic observations from the mocap: what a headset and its controllers or hand tracking
would report for a split's bodies, turned into the model's input the way the library turns them.

Per scenario (seeded, per clip):
- the viewer at the body's eye midpoint (eyes.py), following the head joint, as WebXR's viewer space;
- hands as controller grips, through the inverse of the library's grip table for a profile (xr.py), each
  clip's hold a little off (a per-axis normal offset of `hold_cm` and a rotation of `hold_deg` about a
  random axis, in grip coordinates), or as hand-tracking wrists that vanish while the wrist is outside the
  headset's tracking cameras' field of view (`fov_deg`, horizontal and vertical, about the viewer's
  forward turned `fov_tilt_deg` down: an estimate of a Quest-class headset's camera coverage);
- white tracking noise (`head_noise_mm`, `hand_noise_mm`, `noise_deg`) on every device sample;
- device samples at `rate_hz` with a random phase per clip and `jitter_ms` of timestamp noise: each mocap
  frame (30 Hz) sees the newest sample at or before it, interpolated from the mocap;
- the body the library would have: the true one (`body='true'`), the mean one (`'mean'`), or the height
  calibration's (`'calibrated'`: the median viewer height while the wearer stands straight, as the
  library's HeightCalibration reads it from someone asked to stand; mocap clips hold no calibration pose,
  so standing frames stand in for it, see standing_viewer_heights; then calibration.py);
- the library's default viewer-to-head offset for that height (`offset='default'`), or none (the viewer
  taken as the head joint, as the library did before it had one).
The observation is then built in the canonical frame of the head the library derives (floor under it, its
yaw removed), and the ground truth is re-expressed in that frame for scoring."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import torch

from flag_avatar import rotations as R
from flag_avatar.body.kinematics import fk
from flag_avatar.body.model import BodyModel
from flag_avatar.body.skeleton import LEFT_WRIST, RIGHT_WRIST
from flag_avatar.data.motion import head_yaw, slerp, yaw_rotation
from flag_avatar.data.split import Split
from flag_avatar.device.calibration import (
    arm_spans,
    betas_for_height,
    betas_for_height_and_span,
    height_for_viewer,
    heights_of,
    rest_eyes,
)
from flag_avatar.device.eyes import eye_offsets
from flag_avatar.device.xr import (
    GRIP_GEOMETRY,
    HEIGHT_SIGMA,
    STANDING_EYE_RISE,
    VIEWER_REFERENCE_HEIGHT,
    WEBXR_ROTATIONS,
    grip_offset,
    viewer_to_head,
)

FPS = 30.0
HANDS = ("left", "right")


@dataclass(frozen=True)
class Scenario:
    name: str
    hands: str = "joints"  # 'joints' (exact wrist joints), 'controllers' or 'hand_tracking'
    viewer: str = "head"  # 'head' (the head joint itself) or 'eyes'
    body: str = "true"  # 'true', 'mean' or 'calibrated'
    offset: str = "none"  # 'default' (the library's viewer offset for the body's height) or 'none'
    profile: str = "oculus-touch-v3"
    hold_cm: float = 0.0
    hold_deg: float = 0.0
    head_noise_mm: float = 0.0
    hand_noise_mm: float = 0.0
    noise_deg: float = 0.0
    rate_hz: float = 0.0  # 0: samples on the mocap frames
    jitter_ms: float = 0.0
    fov_deg: tuple[float, float] = (140.0, 120.0)
    fov_tilt_deg: float = 30.0
    calibration_s: float = 10.0
    standing_eye_rise: float = STANDING_EYE_RISE  # the calibration's, for the model set's training data
    # With 'calibrated' controllers: the calibration also reads the arm span from a T-pose held for
    # `tpose_s` (each arm `tpose_deg` off horizontal and forward, its elbow bent as much, per clip).
    arm_span: bool = False
    tpose_deg: float = 8.0
    tpose_s: float = 2.0
    height_sigma: float = HEIGHT_SIGMA  # the calibration's trust in the height, for the model set's data


@dataclass(frozen=True)
class SetCalibration:
    """What a model set's calibration assumes of its training data (the library's STANDING_EYE_RISES and
    HEIGHT_SIGMAS entries for the set), put on every calibrated scenario it is scored on."""

    standing_eye_rise: float = STANDING_EYE_RISE
    height_sigma: float = HEIGHT_SIGMA

    def on(self, sc: Scenario) -> Scenario:
        return replace(sc, standing_eye_rise=self.standing_eye_rise, height_sigma=self.height_sigma)


DEFAULT_CALIBRATION = SetCalibration()  # the default and temporal sets'
IDEAL = Scenario("ideal")
CONTROLLERS = Scenario("controllers", hands="controllers", viewer="eyes", body="calibrated", offset="default",
                       hold_cm=1.5, hold_deg=5.0, head_noise_mm=1.0, hand_noise_mm=2.0, noise_deg=0.5,
                       rate_hz=72.0, jitter_ms=1.0)
HAND_TRACKING = replace(CONTROLLERS, name="hand_tracking", hands="hand_tracking", hold_cm=0.0, hold_deg=0.0,
                        hand_noise_mm=5.0, noise_deg=2.0, rate_hz=90.0)
SCENARIOS = {s.name: s for s in (IDEAL, CONTROLLERS, HAND_TRACKING)}


@dataclass
class DeviceSplit:
    """A split as the library would see it under a scenario: `split` with the observation, betas and
    canonical frame replaced (ground truth re-expressed in that frame), which hands are tracked
    (N,2), the true wrists (N,2,3) in the new frame, and each frame's calibrated height and the standing
    viewer height it came from (m; nan if none)."""

    split: Split
    visible: torch.Tensor
    true_wrists: torch.Tensor
    height: np.ndarray
    scenario: Scenario
    viewer_height: np.ndarray
    arm_span: np.ndarray  # the calibration's T-pose arm span (m; nan if none)


def _rot_about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations by `angle` (...) about unit `axis` (..., 3)."""
    aa = torch.from_numpy(axis * angle[..., None])
    return R.axis_angle_to_matrix(aa).numpy()


def _random_rotations(rng: np.random.Generator, shape: tuple[int, ...], deg: float) -> np.ndarray:
    """Rotations about random axes by normal angles of `deg` standard deviation."""
    if deg <= 0:
        return np.broadcast_to(np.eye(3), (*shape, 3, 3)).copy()
    axis = rng.normal(size=(*shape, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    return _rot_about(axis, np.radians(rng.normal(scale=deg, size=shape)))


def _sample_back(pos: np.ndarray, rot: np.ndarray, clip: np.ndarray, frame: np.ndarray,
                 rng: np.random.Generator, rate: float, jitter_ms: float) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, the pose of the newest device sample at or before it: devices (N,D,3) positions and
    (N,D,3,3) rotations interpolated between the previous frame and this one."""
    if rate <= 0:
        return pos, rot
    n = len(frame)
    prev = np.arange(n) - 1
    ok = np.r_[False, (clip[1:] == clip[:-1]) & (frame[1:] == frame[:-1] + 1)]
    prev = np.where(ok, prev, np.arange(n))
    ids, inv = np.unique(clip, return_inverse=True)
    phase = rng.uniform(0, 1.0 / rate, size=len(ids))[inv]
    t = frame / FPS
    s = phase + np.floor((t - phase) * rate) / rate + rng.normal(scale=jitter_ms / 1000.0, size=n)
    alpha = np.clip(1.0 - (t - s) * FPS, 0.0, 1.0)
    alpha = np.where(ok, alpha, 1.0)
    p = pos[prev] + alpha[:, None, None] * (pos - pos[prev])
    q0 = R.matrix_to_quaternion(torch.from_numpy(rot[prev])).numpy()
    q1 = R.matrix_to_quaternion(torch.from_numpy(rot)).numpy()
    q = slerp(q0, q1, np.broadcast_to(alpha[:, None], q0.shape[:-1]))
    return p, R.quaternion_to_matrix(torch.from_numpy(q)).numpy()


def _held_grip(wrist_p: np.ndarray, wrist_r: np.ndarray, hand: str, m: np.ndarray, o: np.ndarray,
               hold_r: np.ndarray, hold_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The grip poses (N,3), (N,3,3) of a controller held a little off (`hold_r` (N,3,3), `hold_t` (N,3) in
    grip coordinates) by wrist joints at `wrist_p` (N,3) turned `wrist_r` (N,3,3): the inverse of the grip
    table's offset (m, o)."""
    g_r = wrist_r @ WEBXR_ROTATIONS[hand].T @ m.T  # the wrist joint space, then the grip
    g_p = wrist_p - np.einsum("nij,j->ni", g_r, o)
    return g_p + np.einsum("nij,nj->ni", g_r, hold_t), g_r @ hold_r


def _grip_to_wrist(grip_p: np.ndarray, grip_r: np.ndarray, o: np.ndarray) -> np.ndarray:
    """Where the library puts the wrist joint (N,3) of grips (N,3), (N,3,3): the grip table's offset."""
    return grip_p + np.einsum("nij,j->ni", grip_r, o)


def tpose_spans(body: BodyModel, sc: Scenario, betas: np.ndarray, holds: dict,
                rng: np.random.Generator) -> np.ndarray:
    """Per clip, the arm span the library's ArmSpanCalibration reads: the median distance between the wrists
    it derives from the controllers over `sc.tpose_s` of a T-pose held by the clip's true body (`betas`
    (C,10)), each arm off the T-pose by normal angles of `sc.tpose_deg` (up/down and forward/back at the
    shoulder) and its elbow bent by the absolute of one, the controllers held as during the clip (`holds`:
    per hand, per clip rotations and offsets), each sample with the scenario's hand noise (m)."""
    c = len(betas)
    pose = np.zeros((c, 22, 3))
    for shoulder, elbow in ((16, 18), (17, 19)):
        pose[:, shoulder, 1:] = np.radians(rng.normal(scale=sc.tpose_deg, size=(c, 2)))
        pose[:, elbow, 1] = np.radians(np.abs(rng.normal(scale=sc.tpose_deg, size=c)))
    with torch.no_grad():
        joints, rots = fk(body, torch.from_numpy(betas).float(), torch.from_numpy(pose).float())
    joints, rots = joints.double().numpy(), rots.double().numpy()
    geometry = GRIP_GEOMETRY[sc.profile]
    wrists = []
    for hand, joint in zip(HANDS, (LEFT_WRIST, RIGHT_WRIST), strict=True):
        m, o = grip_offset(geometry, hand)
        g_p, g_r = _held_grip(joints[:, joint], rots[:, joint], hand, m, o, *holds[hand])
        wrists.append(_grip_to_wrist(g_p, g_r, o))
    n = max(1, round(sc.tpose_s * (sc.rate_hz or FPS)))
    noise = rng.normal(scale=sc.hand_noise_mm / 1000.0, size=(2, n, c, 3))
    d = np.linalg.norm((wrists[0] + noise[0]) - (wrists[1] + noise[1]), axis=-1)  # (n, c)
    return np.median(d, axis=0)


def standing_eye_rise(split: Split, body: BodyModel, seed: int = 0) -> dict:
    """What HeightCalibration's STANDING_EYE_RISE is fitted to: per clip of `split`, the standing viewer
    height the controllers scenario's calibration reads less the rest eyes of the clip's true body, scaled
    to VIEWER_REFERENCE_HEIGHT; the median over clips, overall and per source (m)."""
    dev = device_split(split, body, CONTROLLERS, seed)
    _, first = np.unique(np.asarray(split.clip_id), return_index=True)
    betas = split.betas.double().numpy()[first]
    rise = [(viewer - rest_eyes(body, b, h)) * VIEWER_REFERENCE_HEIGHT / h
            for b, h, viewer in zip(betas, heights_of(body, betas), dev.viewer_height[first], strict=True)]
    r, source = np.array(rise), np.asarray(split.source)[first]
    return {"clips": len(r), "median": float(np.median(r)),
            "by_source": {split.source_name(int(s)): {"clips": int((source == s).sum()),
                                                      "median": float(np.median(r[source == s]))}
                          for s in np.unique(source)}}


def calibration_errors(split: Split, body: BodyModel, seed: int = 0, rise: float = STANDING_EYE_RISE) -> dict:
    """What the body calibration's HEIGHT_SIGMA and ARM_SPAN_SIGMA are fitted to: per clip of `split`, the
    controllers scenario's calibrated height (from the standing viewer) and T-pose arm span less the true
    body's, with the standing eye rise `rise`; their median, robust spread (1.4826 x the median absolute
    deviation) and root mean square, m."""
    dev = device_split(split, body, replace(CONTROLLERS, arm_span=True, standing_eye_rise=rise), seed)
    _, first = np.unique(np.asarray(split.clip_id), return_index=True)
    betas = split.betas.double().numpy()[first]
    standing = np.array([height_for_viewer(body, float(y), rise=rise)
                         for y in dev.viewer_height[first]])

    def spread(miss: np.ndarray) -> dict:
        med = float(np.median(miss))
        return {"median": med, "sigma": float(1.4826 * np.median(np.abs(miss - med))),
                "rms": float(np.sqrt(np.mean(miss**2)))}

    return {"clips": len(first), "height": spread(standing - heights_of(body, betas)),
            "arm_span": spread(dev.arm_span[first] - arm_spans(body, betas))}


def standing_viewer_heights(viewer_y: np.ndarray, clip: np.ndarray, frame: np.ndarray,
                            contacts: np.ndarray | None, calibration_s: float) -> np.ndarray:
    """Per clip (in np.unique order), the viewer height the library's HeightCalibration reads while the
    wearer stands straight: the median over the frames where both feet are down (the ground truth's
    contacts) and the viewer is at least at the clip's median height. A clip with less than half a second
    of them (or a build without contacts) takes the 90th percentile over its first `calibration_s`."""
    ids = np.unique(clip)
    t = frame / FPS
    both = None if contacts is None else (contacts[:, 0] | contacts[:, 2]) & (contacts[:, 1] | contacts[:, 3])
    out = np.empty(len(ids))
    for k, c in enumerate(ids):
        m = clip == c
        y = viewer_y[m]
        if both is not None:
            stand = both[m] & (y >= np.median(y))
            if stand.sum() >= FPS / 2:
                out[k] = np.median(y[stand])
                continue
        early = t[m] - t[m].min() < calibration_s
        out[k] = np.percentile(y[early], 90)
    return out


def device_split(split: Split, body: BodyModel, scenario: Scenario, seed: int = 0) -> DeviceSplit:
    """`split` (whole clips, frames in order) under `scenario`; the same seed gives the same split."""
    if split.yaw is None or split.origin is None:
        raise ValueError(f"{split.path}: device observations need the split's 'yaw' and 'origin' fields")
    sc, n = scenario, len(split)
    rng = np.random.default_rng(seed)
    clip, frame = np.asarray(split.clip_id), np.asarray(split.frame)
    ids, first, inv = np.unique(clip, return_index=True, return_inverse=True)
    yaw0 = yaw_rotation(split.yaw.double().numpy())  # canonical -> world
    origin0 = split.origin.double().numpy()
    floor_world = origin0[:, 1]
    obs = split.obs.double()
    rot = yaw0[:, None] @ R.rot6d_to_matrix(obs[..., :6]).numpy()  # (N,3,3,3) world head, wrists
    pos = np.einsum("nij,ndj->ndi", yaw0, obs[..., 6:9].numpy()) + origin0[:, None]
    betas = split.betas.double()

    # The viewer, at the eyes (or the head joint), as WebXR's viewer space.
    view_p, view_r = pos[:, 0].copy(), rot[:, 0] @ WEBXR_ROTATIONS["head"]
    if sc.viewer == "eyes":
        uniq, back = np.unique(betas.numpy(), axis=0, return_inverse=True)
        eyes = eye_offsets(body, torch.from_numpy(uniq)).numpy()[back.reshape(-1)]
        view_p = view_p + np.einsum("nij,nj->ni", rot[:, 0], eyes)
    # The hands as their devices report them.
    hand_p, hand_r = pos[:, 1:].copy(), rot[:, 1:].copy()
    grips, holds = {}, {}
    if sc.hands == "controllers":
        geometry = GRIP_GEOMETRY[sc.profile]
        for k, hand in enumerate(HANDS):
            m, o = grip_offset(geometry, hand)
            holds[hand] = (_random_rotations(rng, (len(ids),), sc.hold_deg),
                           rng.normal(scale=sc.hold_cm / 100.0, size=(len(ids), 3)))  # per clip
            g_p, g_r = _held_grip(pos[:, 1 + k], rot[:, 1 + k], hand, m, o, holds[hand][0][inv],
                                  holds[hand][1][inv])
            grips[hand] = (g_p, g_r, m, o)
    devices_p = np.concatenate([view_p[:, None], hand_p], 1)
    devices_r = np.concatenate([view_r[:, None], hand_r], 1)
    if grips:
        devices_p[:, 1:] = np.stack([grips[h][0] for h in HANDS], 1)
        devices_r[:, 1:] = np.stack([grips[h][1] for h in HANDS], 1)
    devices_p, devices_r = _sample_back(devices_p, devices_r, clip, frame, rng, sc.rate_hz, sc.jitter_ms)
    noise_mm = np.array([sc.head_noise_mm, sc.hand_noise_mm, sc.hand_noise_mm])
    devices_p = devices_p + rng.normal(size=devices_p.shape) * noise_mm[None, :, None] / 1000.0
    devices_r = devices_r @ _random_rotations(rng, (n, 3), sc.noise_deg)

    # What the library makes of them: the calibrated body, the head joint, the wrists.
    heights = np.full(len(ids), np.nan)  # per clip
    standing = np.full(len(ids), np.nan)
    spans = np.full(len(ids), np.nan)
    if sc.body == "calibrated":
        standing = standing_viewer_heights(devices_p[:, 0, 1] - floor_world, clip, frame, split.contacts,
                                           sc.calibration_s)
        heights = np.array([height_for_viewer(body, float(y), rise=sc.standing_eye_rise) for y in standing])
        if sc.arm_span:
            if not grips:
                raise ValueError(f"scenario {sc.name!r}: the arm span is read from controllers "
                                 "(hands='controllers')")
            # Its own draws, so the other scenarios' stay as they were.
            spans = tpose_spans(body, sc, betas.numpy()[first], holds, np.random.default_rng([seed, 1]))
            clip_betas = np.stack([betas_for_height_and_span(body, h, a, sc.height_sigma)
                                   for h, a in zip(heights, spans, strict=True)])
            heights = heights_of(body, clip_betas)  # the calibrated body's: the viewer offset scales with it
        else:
            clip_betas = np.stack([betas_for_height(body, h) for h in heights])
        new_betas = torch.from_numpy(clip_betas[inv])
    elif sc.body == "mean":
        new_betas = torch.zeros_like(betas)
    else:
        new_betas = betas
    head_r = devices_r[:, 0] @ WEBXR_ROTATIONS["head"].T
    head_p = devices_p[:, 0].copy()
    if sc.offset == "default":
        off = np.stack([viewer_to_head(None if math.isnan(h) else float(h)) for h in heights])[inv]
        head_p = head_p + np.einsum("nij,nj->ni", devices_r[:, 0], off)
    wrist_p, wrist_r = devices_p[:, 1:].copy(), devices_r[:, 1:].copy()
    for k, hand in enumerate(HANDS):
        if hand in grips:
            m, o = grips[hand][2], grips[hand][3]
            wrist_p[:, k] = _grip_to_wrist(devices_p[:, 1 + k], devices_r[:, 1 + k], o)
            wrist_r[:, k] = devices_r[:, 1 + k] @ m @ WEBXR_ROTATIONS[hand]
    visible = np.ones((n, 2))
    if sc.hands == "hand_tracking":
        d = np.einsum("nji,nkj->nki", devices_r[:, 0], wrist_p - devices_p[:, :1])  # viewer coordinates
        tilt = math.radians(sc.fov_tilt_deg)  # the cameras' axis: forward (-z) turned down about x
        c, s = math.cos(tilt), math.sin(tilt)
        d = np.stack([d[..., 0], c * d[..., 1] - s * d[..., 2], s * d[..., 1] + c * d[..., 2]], -1)
        ahead = -d[..., 2]
        h = np.degrees(np.arctan2(np.abs(d[..., 0]), ahead))
        v = np.degrees(np.arctan2(np.abs(d[..., 1]), ahead))
        visible = ((ahead > 0) & (h <= sc.fov_deg[0] / 2) & (v <= sc.fov_deg[1] / 2)).astype(np.float64)

    # The canonical frame of the derived head; the ground truth re-expressed in it.
    yaw = head_yaw(head_r)
    to_canon = yaw_rotation(-yaw)
    origin = np.stack([head_p[:, 0], floor_world, head_p[:, 2]], -1)
    dev_p = np.concatenate([head_p[:, None], wrist_p], 1)
    dev_r = np.concatenate([head_r[:, None], wrist_r], 1)
    cp = np.einsum("nij,ndj->ndi", to_canon, dev_p - origin[:, None])
    cr = to_canon[:, None] @ dev_r
    new_obs = torch.cat([R.matrix_to_rot6d(torch.from_numpy(cr)), torch.from_numpy(cp)], -1)
    turn = torch.from_numpy(to_canon @ yaw0)  # old canonical -> new canonical
    shift = torch.from_numpy(np.einsum("nij,nj->ni", to_canon, origin0 - origin))
    joints = torch.einsum("nij,nkj->nki", turn, split.joints.double()) + shift[:, None]
    pose = split.pose.double().clone()
    pose[:, 0] = R.matrix_to_axis_angle(turn @ R.axis_angle_to_matrix(pose[:, 0]))
    trans = split.trans.double() + joints[:, 0] - split.joints.double()[:, 0]
    out = replace(split, obs=new_obs.float(), betas=new_betas.float(), joints=joints.float(),
                  pose=pose.float(), trans=trans.float(), yaw=torch.from_numpy(yaw).float(),
                  origin=torch.from_numpy(origin).float())
    return DeviceSplit(out, torch.from_numpy(visible).float(), joints[:, [LEFT_WRIST, RIGHT_WRIST]].float(),
                       heights[inv], sc, standing[inv], spans[inv])
