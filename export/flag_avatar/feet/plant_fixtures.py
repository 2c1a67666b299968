"""Golden vectors of the planted feet, shared with the TypeScript suite (tests/fixtures/feet-plant.json):
scripted streams through `plant.FootPlanter`, which tests/unit/feet-golden.test.ts runs through the
library's FootPlanter.

    python -m flag_avatar.feet.plant_fixtures

The streams: standing with the head swaying, a walk with alternating contacts, a crouch that needs the
pelvis drop, a leg stretched past the drop, a body sinking below a raised floor, a tracking gap and a
teleport, and a reset. Poses are scripted on the shipped body's skeleton (its rest joints and shape
directions are in the fixture), not decoded by a model, so the vectors do not move when a model is
retrained. Inputs are written at 6 decimals and read as float32 (the library's arrays).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace

import numpy as np
import torch
from torch import Tensor

from flag_avatar import rotations as R
from flag_avatar.body.kinematics import kinematic_chain
from flag_avatar.body.load import default_body_path, load_body
from flag_avatar.body.skeleton import HEAD, JOINT_NAMES, NUM_BETAS, NUM_JOINTS, PARENTS, POSE_DIM
from flag_avatar.feet.plant import (
    F64,
    FEET_DEFAULTS,
    KINEMATIC_CONTACT_DEFAULTS,
    LEGS,
    RELEASES,
    FeetOptions,
    FootPlanter,
    PlantedFrame,
    PlantSkeleton,
)
from flag_avatar.fixtures import write_json

FIXTURE = "feet-plant.json"
LEG_JOINTS = tuple(j for hip, knee, ankle, _ in LEGS for j in (hip, knee, ankle))
DIGITS_IN, DIGITS_OUT = 6, 8
SPINE1 = JOINT_NAMES.index("spine1")


@dataclass
class Frame:
    """One scripted frame: the solved body before planting (canonical root and world root) and the
    tracker head; contacts None: the planter's KinematicContacts estimates them."""

    time: float
    pose: np.ndarray  # (66,) world-frame local axis-angle (root turned into the world)
    root: np.ndarray  # (3,) the canonical root (yaw removed): the pose's root as solve() returns it
    translation: np.ndarray  # (3,)
    contacts: tuple[float, float] | None = None
    reset_before: bool = False


@dataclass
class Stream:
    name: str
    about: str
    betas: np.ndarray
    options: FeetOptions
    frames: list[Frame]


def _leg_pose(yaw: float, hips: tuple[float, float], knees: tuple[float, float],
              ankles: tuple[float, float] = (0.0, 0.0), spread: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(66,) world pose and (3,) canonical root: the root turned by `yaw` about +y (and tipped 0.05 rad
    forward), hips flexed about x (positive: the thigh forward), knees bent, ankles flexed."""
    pose = np.zeros((NUM_JOINTS, 3))
    tip = R.axis_angle_to_matrix(torch.tensor([0.05, 0.0, 0.0], dtype=F64))
    turn = R.axis_angle_to_matrix(torch.tensor([0.0, yaw, 0.0], dtype=F64))
    pose[0] = R.matrix_to_axis_angle(turn @ tip).numpy()
    pose[SPINE1] = (0.08, 0.02, 0.0)  # a little lean, so the upper body is not a stick
    for s, (hip, knee, ankle, _) in enumerate(LEGS):
        pose[hip] = (-hips[s], 0.0, (spread if s == 0 else -spread))
        pose[knee] = (knees[s], 0.0, 0.0)
        pose[ankle] = (ankles[s], 0.0, 0.0)
    return pose.reshape(-1), R.matrix_to_axis_angle(tip).numpy()


def _forward(yaw: float) -> np.ndarray:
    return np.array([math.sin(yaw), 0.0, math.cos(yaw)])


def sway() -> Stream:
    frames = []
    for i in range(40):
        t = i / 30
        pose, root = _leg_pose(0.3, (0.05, -0.03), (0.1, 0.08))
        side = 0.05 * math.sin(2 * math.pi * t / 1.2)
        trans = np.array([0.4 + side * math.cos(0.3), 0.025 + 0.01 * math.sin(2 * math.pi * t), -0.2])
        frames.append(Frame(t, pose, root, trans))
    return Stream("sway", "standing, the body swaying 5 cm; contacts estimated (KinematicContacts)",
                  np.zeros(NUM_BETAS), FEET_DEFAULTS, frames)


def _walk_frames(count: int, yaw: float, contacts: bool, seed: int) -> list[Frame]:
    """A walk: hips swing 0.35 rad, the swing knee bends, and the body moves so the stance foot (the leg
    swinging back) stays about where it is, 3 cm over the floor, as a model's might; frame times uneven."""
    frames, amp, leg, t = [], 0.35, 0.85, 0.0
    g = np.random.default_rng(seed)
    for i in range(count):
        if i:
            t += (1 / 30) * (1 + 0.3 * (g.random() - 0.5))
        phase = 2 * math.pi * t / 1.1
        c, swing = math.cos(phase), amp * math.sin(phase)
        hips = (swing, -swing)
        knees = (0.1 + 0.9 * max(0.0, c), 0.1 + 0.9 * max(0.0, -c))
        pose, root = _leg_pose(yaw, hips, knees)
        half = math.floor((phase + math.pi / 2) / math.pi)  # even: the right foot's stance, odd: the left's
        ahead = leg * math.sin(swing) * (1 if half % 2 == 0 else -1)
        forward = leg * math.sin(amp) * (2 * half + 1) + ahead
        trans = np.array([0.0, 0.03 + leg * (math.cos(swing) - 1), 0.0]) + forward * _forward(yaw)
        # Mid-stance at hip angle 0 going back; the probability crosses the hysteresis band (0.4..0.6).
        left = 0.5 - 0.5 * c
        frames.append(Frame(t, pose, root, trans, (left, 1.0 - left) if contacts else None))
    return frames


def walk() -> Stream:
    return Stream("walk", "a walk with alternating contacts (given), uneven frame times, betas",
                  np.linspace(-1.0, 1.0, NUM_BETAS), FEET_DEFAULTS, _walk_frames(50, -0.6, True, 3))


def walk_estimated() -> Stream:
    return Stream("walk_estimated", "the walk with its contacts estimated (KinematicContacts)",
                  np.zeros(NUM_BETAS), FEET_DEFAULTS, _walk_frames(40, 2.0, False, 4))


def crouch() -> Stream:
    frames = []
    for i in range(36):
        t = i / 30
        rise = 0.12 * math.sin(math.pi * min(1.0, t / 1.0))  # the model's body floats up and back down
        pose, root = _leg_pose(1.2, (0.02, 0.02), (0.02, 0.03))
        frames.append(Frame(t, pose, root, np.array([-0.3, 0.01 + rise, 0.5]), (1.0, 1.0)))
    return Stream("crouch", "both feet planted while the model's straight-legged body rises 12 cm: the "
                  "pelvis drops to keep the legs within their length", np.zeros(NUM_BETAS), FEET_DEFAULTS,
                  frames)


def stretch() -> Stream:
    frames = []
    for i in range(24):
        t = i / 30
        pose, root = _leg_pose(0.0, (0.0, 0.25), (0.0, 0.3))
        frames.append(Frame(t, pose, root, np.array([0.1 * t, 0.02 + 0.3 * t, 0.0]), (1.0, 1.0)))
    return Stream("stretch", "the body rises 30 cm/s, beyond the pelvis drop: each leg is let go "
                  "('stretch') and blends back to the model's", np.full(NUM_BETAS, 0.5), FEET_DEFAULTS,
                  frames)


def slip() -> Stream:
    frames = []
    for i in range(30):
        t = i / 30
        pose, root = _leg_pose(-0.4, (0.04, 0.0), (0.08, 0.06))
        frames.append(Frame(t, pose, root, np.array([0.25 * t, 0.02, 0.1 * t]), (1.0, 1.0)))
    return Stream("slip", "both feet planted while the model's whole body glides away at 27 cm/s: each "
                  "foot is let go ('slip') once the model's is 10 cm from it, and planted again",
                  np.zeros(NUM_BETAS), FEET_DEFAULTS, frames)


def sink() -> Stream:
    frames = []
    floor = 0.1
    for i in range(20):
        t = i / 30
        pose, root = _leg_pose(2.5, (0.1, -0.2), (0.3, 0.1), (0.2, -0.3))
        frames.append(Frame(t, pose, root, np.array([0.0, floor - 0.045 * i, 0.0]), (0.0, 0.0)))
    return Stream("sink", "no contact, a floor at 0.1 m and a body sinking 85 cm through it: the leg IK "
                  "lifts every sole point onto the floor, and the body rises where the legs cannot fold more",
                  np.zeros(NUM_BETAS),
                  replace(FEET_DEFAULTS, floor_height=floor), frames)


def gap_teleport() -> Stream:
    frames = []
    t = 0.0
    x = 0.0
    for i in range(40):
        t += 0.8 if i == 12 else -0.1 if i == 32 else 1 / 30 if i else 0.0  # a gap; time going back
        x += 0.9 if i == 24 else 0.0  # a teleport
        x += 0.004
        pose, root = _leg_pose(0.5, (0.06, 0.0), (0.12, 0.1))
        frames.append(Frame(t, pose, root, np.array([x, 0.03, 0.2]), None))
    return Stream("gap_teleport", "standing, contacts estimated; a 0.8 s gap, a 0.9 m teleport and time "
                  "going back each release both feet", np.zeros(NUM_BETAS), FEET_DEFAULTS, frames)


def reset_stream() -> Stream:
    frames = []
    for i in range(30):
        t = i / 30
        pose, root = _leg_pose(-1.0, (0.0, 0.1), (0.05, 0.2))
        frames.append(Frame(t, pose, root, np.array([0.005 * i, 0.05, -0.0025 * i]),
                            (0.9, 0.8), reset_before=i == 15))
    return Stream("reset", "both feet planted, reset() before frame 15, a floor at -0.02 m and a 0.3 s "
                  "release blend", np.zeros(NUM_BETAS),
                  replace(FEET_DEFAULTS, floor_height=-0.02, release_time=0.3), frames)


STREAMS: tuple[Callable[[], Stream], ...] = (
    sway, walk, walk_estimated, crouch, stretch, slip, sink, gap_teleport, reset_stream,
)


def skeleton_of_shipped_body() -> PlantSkeleton:
    path = default_body_path()
    if path is None:
        raise FileNotFoundError("no body asset under public/models; the feet fixture is made on it")
    return PlantSkeleton.of(load_body(path))


def _f32(x: np.ndarray | list[float]) -> Tensor:
    return torch.as_tensor(np.asarray(x, dtype=np.float32), dtype=F64)


def stream_inputs(frame: dict) -> dict[str, Tensor]:
    """A fixture frame's inputs as the planter reads them (float32, as the library's arrays), one stream."""
    world = _f32(frame["world_pose"])
    pose = world.clone()
    pose[:3] = _f32(frame["root"])
    return {"pose": pose[None], "world_pose": world[None], "translation": _f32(frame["translation"])[None],
            "time": torch.tensor([frame["time"]], dtype=F64), "head": _f32(frame["head"])[None]}


def run_stream(skeleton: PlantSkeleton, stream: dict) -> list[PlantedFrame]:
    """Plants a fixture stream (inputs as written in the fixture) frame by frame."""
    planter = FootPlanter(skeleton, 1, FeetOptions(**stream["options"]))
    betas = _f32(stream["betas"])[None]
    out = []
    for frame in stream["frames"]:
        if frame["reset_before"]:
            planter.reset()
        x = stream_inputs(frame)
        local = R.axis_angle_to_matrix(x["world_pose"].reshape(1, -1, 3))
        j, _ = kinematic_chain(skeleton.rest(betas), local)
        contacts = None if frame["contacts"] is None else torch.tensor([frame["contacts"]], dtype=F64)
        out.append(planter.plant(betas, x["pose"], x["world_pose"], x["translation"],
                                 j + x["translation"][:, None], x["time"], x["head"], contacts))
    return out


def _head(skeleton: PlantSkeleton, betas: np.ndarray, f: Frame) -> np.ndarray:
    j, _ = kinematic_chain(skeleton.rest(torch.as_tensor(betas[None], dtype=F64)),
                           R.axis_angle_to_matrix(torch.as_tensor(f.pose, dtype=F64).reshape(1, -1, 3)))
    return j[0, HEAD].numpy() + f.translation


def _r(x: np.ndarray | Tensor, digits: int) -> list[float]:
    return [round(float(v), digits) for v in np.asarray(x, dtype=np.float64).reshape(-1)]


def _expected(r: PlantedFrame) -> dict:
    rep = r.report

    def release(code: int) -> str | None:
        return None if code == 0 else RELEASES[code - 1]

    return {
        "leg_pose": _r(r.world_pose.reshape(-1, NUM_JOINTS, 3)[0, list(LEG_JOINTS)], DIGITS_OUT),
        "translation": _r(r.translation[0], DIGITS_OUT),
        "joints": _r(r.joints[0], DIGITS_OUT),
        "contact": _r(rep.contact[0], DIGITS_OUT),
        "planted": [bool(v) for v in rep.planted[0]],
        "weight": _r(rep.weight[0], DIGITS_OUT),
        "released": [release(int(v)) for v in rep.released[0]],
        "pelvis_drop": round(float(rep.pelvis_drop[0]), DIGITS_OUT),
        "floor_lift": round(float(rep.floor_lift[0]), DIGITS_OUT),
        "restart": release(int(rep.restart[0])),
    }


def ts_options(o: FeetOptions) -> dict[str, float]:
    """FeetOptions under the library's names (camelCase)."""
    def camel(k: str) -> str:
        head, *rest = k.split("_")
        return head + "".join(w.title() for w in rest)
    return {camel(k): v for k, v in asdict(o).items()}


def fixture_skeleton(fixture: dict) -> PlantSkeleton:
    sk = fixture["skeleton"]
    return PlantSkeleton(torch.tensor(sk["rest_joints"], dtype=F64).reshape(NUM_JOINTS, 3),
                         torch.tensor(sk["rest_joint_dirs"], dtype=F64).reshape(NUM_JOINTS, 3, NUM_BETAS))


def feet_vectors() -> dict:
    body = skeleton_of_shipped_body()
    head = {"skeleton": {"parents": list(PARENTS), "rest_joints": _r(body.rest_joints, 9),
                         "rest_joint_dirs": _r(body.rest_joint_dirs, 9)}}
    skeleton = fixture_skeleton(head)  # as written, so both suites plant on the same numbers
    streams = []
    for make in STREAMS:
        s = make()
        frames = [{
            "time": round(f.time, DIGITS_IN),
            "world_pose": _r(f.pose, DIGITS_IN),
            "root": _r(f.root, DIGITS_IN),
            "translation": _r(f.translation, DIGITS_IN),
            "head": _r(_head(skeleton, s.betas, f), DIGITS_IN),
            "contacts": None if f.contacts is None else _r(np.array(f.contacts), DIGITS_IN),
            "reset_before": f.reset_before,
        } for f in s.frames]
        stream = {"name": s.name, "about": s.about, "betas": _r(s.betas, DIGITS_IN),
                  "options": asdict(s.options), "ts_options": ts_options(s.options), "frames": frames}
        for frame, r in zip(frames, run_stream(skeleton, stream), strict=True):
            frame["expected"] = _expected(r)
        streams.append(stream)
    return {
        "about": "planted feet (web/src/feet/planter.ts FootPlanter with contacts.ts KinematicContacts, "
        "flag_avatar.feet.plant) on scripted streams; regenerate with "
        "python -m flag_avatar.feet.plant_fixtures",
        "feet_defaults": ts_options(FEET_DEFAULTS),
        "kinematic_contact_defaults": asdict(KINEMATIC_CONTACT_DEFAULTS),
        **head,
        "leg_joints": list(LEG_JOINTS),
        "pose_dim": POSE_DIM,
        "streams": streams,
    }


def main() -> None:
    print(f"wrote {write_json(FIXTURE, feet_vectors()).name}")


if __name__ == "__main__":
    main()
