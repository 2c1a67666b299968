"""Planted feet, the reference for web/src/feet: `FootPlanter` mirrors planter.ts (FootPlanter,
FEET_DEFAULTS) and `KinematicContacts` mirrors contacts.ts's interim contact estimate, operation for
operation in float64, batched over independent streams (one row per stream, one call per frame), and
`plant_clips` plants whole clips at once.

While a foot is in contact its ankle is held where it touched down (horizontally where it was, led a little
along its motion, lowered so its sole is on the floor) and the two-bone leg IK (hands.ik.solve_two_bone, the
library's solveTwoBone) keeps it there as the pelvis moves; the body lowers rather than stretch a planted leg
(following what the legs need with a critically damped lag), near full extension the IK eases the leg's
reach, a leg that would stretch further or a foot whose contact ends is let go over a blend, and every sole
point stays above the floor. Golden vectors: tests/fixtures/feet-plant.json
(`python -m flag_avatar.feet.plant_fixtures`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch
from torch import Tensor

from flag_avatar import rotations as R
from flag_avatar.body.kinematics import kinematic_chain
from flag_avatar.body.skeleton import JOINT_NAMES, NUM_BETAS, NUM_JOINTS, PARENTS, POSE_DIM
from flag_avatar.data.contacts import SOLE_HEIGHTS
from flag_avatar.feet.blend import ease, eased_goal, follow, lead_share, nlerp, nlerp_batched, rotate
from flag_avatar.hands.ik import rotation_between, solve_two_bone

F64 = torch.float64
# Time constant (s) of the ankle's horizontal velocity that touchdown_lead reads: a frame's own step at 30 Hz,
# a few frames' at 72-120 Hz, where one step is mostly noise.
LEAD_VELOCITY_TIME = 0.03
SIDES = ("left", "right")
# Each leg's chain (hip, knee, ankle, foot: the ball of the foot), left then right.
LEGS = tuple(
    tuple(JOINT_NAMES.index(f"{side}_{j}") for j in ("hip", "knee", "ankle", "foot")) for side in SIDES
)
SOLE_ANKLE, SOLE_FOOT = float(SOLE_HEIGHTS[0]), float(SOLE_HEIGHTS[2])
# Why a foot was let go (FootRelease) or a stream restarted (FeetReport.restart); 0: neither.
RELEASES = ("contact", "stretch", "gap", "teleport", "reset", "slip")
CONTACT, STRETCH, GAP, TELEPORT, RESET, SLIP = range(1, 7)


class PlantInputError(ValueError):
    """A planter input of the wrong shape or value; names the field."""

    def __init__(self, field_name: str, message: str) -> None:
        super().__init__(f"{field_name}: {message}")
        self.field = field_name


@dataclass(frozen=True)
class FeetOptions:
    """planter.ts's FeetOptions (see its comments); FEET_DEFAULTS are the library's."""

    floor_height: float = 0.0
    release_time: float = 0.15
    max_pelvis_drop: float = 0.15
    stretch_limit: float = 0.995
    max_slip: float = 0.15
    drop_time: float = 0.15
    soft_reach: float = 0.97
    contact_on: float = 0.4
    contact_off: float = 0.3
    touchdown_lead: float = 0.09
    max_gap: float = 0.5
    teleport_distance: float = 0.5


FEET_DEFAULTS = FeetOptions()


@dataclass(frozen=True)
class KinematicContactOptions:
    """contacts.ts's KinematicContactOptions; KINEMATIC_CONTACT_DEFAULTS are the library's."""

    on_height: float = 0.12
    off_height: float = 0.18
    on_speed: float = 0.3
    off_speed: float = 0.6
    speed_time_constant: float = 0.1


KINEMATIC_CONTACT_DEFAULTS = KinematicContactOptions()


class ContactSource(Protocol):
    """Where the planter's contacts come from (contacts.ts's ContactSource), batched over streams."""

    def estimate(self, joints: Tensor, time: Tensor, floor: Tensor, restart: Tensor) -> Tensor:
        """(B,2) [left, right] contact probabilities from (B,22,3) world joints before planting, (B,)
        times in s, floor heights, and whether each stream restarted at this frame."""
        ...

    def reset(self, mask: Tensor) -> None:
        """Forgets the past of the streams where `mask` (B,) is set."""
        ...


def sole_heights(joints: Tensor, floor: Tensor) -> Tensor:
    """(B,2) lowest sole point of each foot (ankle and ball lowered to the sole) above the floor (B,)."""
    out = [torch.minimum(joints[:, a, 1] - SOLE_ANKLE, joints[:, f, 1] - SOLE_FOOT) for _, _, a, f in LEGS]
    return torch.stack(out, -1) - floor[:, None]


class _KinematicStream:
    """One stream of contacts.ts's KinematicContacts, in plain floats."""

    def __init__(self, o: KinematicContactOptions) -> None:
        self.o = o
        self.on = [False, False]
        self.speed = [0.0, 0.0]
        self.last = [0.0, 0.0, 0.0, 0.0]  # x, z of each foot's midpoint
        self.last_time: float | None = None

    def reset(self) -> None:
        self.on, self.speed, self.last_time = [False, False], [0.0, 0.0], None

    def estimate(self, joints: list[list[float]], time: float, floor: float, restart: bool) -> list[float]:
        if restart:
            self.reset()
        o = self.o
        dt = 0.0 if self.last_time is None else time - self.last_time
        out = [0.0, 0.0]
        for s, (_, _, ankle, foot) in enumerate(LEGS):
            x = 0.5 * (joints[ankle][0] + joints[foot][0])
            z = 0.5 * (joints[ankle][2] + joints[foot][2])
            if dt > 0:
                v = math.hypot(x - self.last[s * 2], z - self.last[s * 2 + 1]) / dt
                self.speed[s] += (v - self.speed[s]) * (1 - math.exp(-dt / o.speed_time_constant))
            self.last[s * 2], self.last[s * 2 + 1] = x, z
            h = min(joints[ankle][1] - SOLE_ANKLE, joints[foot][1] - SOLE_FOOT) - floor
            v = self.speed[s]
            self.on[s] = (h <= o.off_height and v <= o.off_speed) if self.on[s] else (
                h <= o.on_height and v <= o.on_speed)
            out[s] = 1.0 if self.on[s] else 0.0
        self.last_time = time
        return out


class KinematicContacts:
    """The interim contact estimate: a foot is down while it is low and slow on the solved stream (0 or 1),
    with hysteresis; contacts.ts's KinematicContacts, one row per stream."""

    def __init__(self, streams: int, options: KinematicContactOptions = KINEMATIC_CONTACT_DEFAULTS) -> None:
        self.streams = [_KinematicStream(options) for _ in range(streams)]

    def reset(self, mask: Tensor) -> None:
        for k in torch.nonzero(mask.to(torch.bool)).flatten().tolist():
            self.streams[k].reset()

    def estimate(self, joints: Tensor, time: Tensor, floor: Tensor, restart: Tensor) -> Tensor:
        j, t, f, r = joints.to(F64).tolist(), time.tolist(), floor.tolist(), restart.tolist()
        out = [s.estimate(j[k], t[k], f[k], r[k]) for k, s in enumerate(self.streams)]
        return torch.tensor(out, dtype=F64).reshape(len(self.streams), 2)


@dataclass(frozen=True)
class PlantSkeleton:
    """What the planter needs of a body: rest joints linear in betas (J = J0 + dJ betas), as the library's
    SkeletonData, in float64."""

    rest_joints: Tensor  # (22,3)
    rest_joint_dirs: Tensor  # (22,3,10)

    @classmethod
    def of(cls, body: object) -> PlantSkeleton:
        """A `BodyModel` (its joint template and shape directions) or any body whose `rest_joints(betas)`
        is linear in float64 betas (the stick figure)."""
        template, dirs = getattr(body, "joints_template", None), getattr(body, "joint_shapedirs", None)
        if isinstance(template, Tensor) and isinstance(dirs, Tensor):
            return cls(template.detach().to(F64).reshape(NUM_JOINTS, 3), dirs.detach().to(F64))
        rest = body.rest_joints  # type: ignore[attr-defined]
        base = rest(torch.zeros(1, NUM_BETAS, dtype=F64))[0].to(F64)
        unit = rest(torch.eye(NUM_BETAS, dtype=F64)).to(F64) - base
        return cls(base, unit.permute(1, 2, 0).contiguous())

    def rest(self, betas: Tensor) -> Tensor:
        """(B,22,3) rest joints of (B,10) betas."""
        return self.rest_joints + torch.einsum("jck,bk->bjc", self.rest_joint_dirs, betas.to(F64))


@dataclass
class PlantReport:
    """What planting did to a frame, per stream (planter.ts's FeetReport)."""

    contact: Tensor  # (B,2) this frame's contact probability, as the source gave it
    planted: Tensor  # (B,2) bool: held after this frame
    weight: Tensor  # (B,2) how much of the held position the foot took
    released: Tensor  # (B,2) int: RELEASES code + 1 on the frame a planted foot is let go, else 0
    pelvis_drop: Tensor  # (B,) m the body was lowered
    floor_lift: Tensor  # (B,) m the body was raised to keep the soles above the floor
    restart: Tensor  # (B,) int: GAP, TELEPORT, RESET or 0


@dataclass
class PlantedFrame:
    """A frame of B streams after planting: poses (B,66) (canonical and world root), translation (B,3),
    world joints (B,22,3), global rotations (B,22,3,3), all float64, and the report."""

    pose: Tensor
    world_pose: Tensor
    translation: Tensor
    joints: Tensor
    rotations: Tensor
    report: PlantReport


def _check(name: str, x: Tensor, shape: tuple[int, ...]) -> Tensor:
    if not isinstance(x, Tensor):
        raise PlantInputError(name, f"expected a tensor, got {type(x).__name__}")
    if tuple(x.shape) != shape:
        raise PlantInputError(name, f"expected shape {shape}, got {tuple(x.shape)}")
    if not bool(torch.isfinite(x).all()):
        raise PlantInputError(name, "expected finite values")
    return x.to(F64)


def _round_f32(x: Tensor) -> Tensor:
    """What a Float32Array keeps of x: the library's poses and translations are float32."""
    return x.to(torch.float32).to(F64)


class _Stream:
    """What one stream's planting carries from frame to frame (planter.ts's FootPlanter fields), and the
    frame-by-frame decisions, in plain floats as the library's doubles."""

    def __init__(self) -> None:
        self.held = [False, False]
        self.weight = [0.0, 0.0]
        self.anchor = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        self.turn = [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]]  # each held foot's world rotation
        self.last_time: float | None = None
        self.last_head = [0.0, 0.0, 0.0]
        self.pending_reset = False
        self.drop = 0.0
        self.drop_speed = 0.0
        self.velocity = [[0.0, 0.0], [0.0, 0.0]]  # each model ankle's smoothed horizontal velocity (x, z)
        self.last_ankle = [[0.0, 0.0], [0.0, 0.0]]

    def reset(self) -> None:
        self.last_time = None
        self.pending_reset = True

    def begin(self, o: FeetOptions, time: float, head: list[float]) -> tuple[int, float, list[int]]:
        """A new frame: whether the stream restarts here (a reset, a gap, a teleport: both feet let go),
        the time step (0 on a restart) and what each foot released."""
        restart, dt = (RESET if self.pending_reset else 0), 0.0
        if self.last_time is not None:
            dt = time - self.last_time
            moved = math.hypot(head[0] - self.last_head[0], head[1] - self.last_head[1],
                               head[2] - self.last_head[2])
            if not dt > 0 or dt > o.max_gap:
                restart = GAP
            elif moved > o.teleport_distance:
                restart = TELEPORT
        released = [0, 0]
        if restart:
            for s in range(2):
                if self.held[s]:
                    released[s] = restart
                self.held[s], self.weight[s] = False, 0.0
            dt, self.drop, self.drop_speed = 0.0, 0.0, 0.0
        self.pending_reset = False
        self.last_time, self.last_head = time, list(head)
        return restart, dt, released

    def decide(self, o: FeetOptions, floor: float, contacts: list[float], ankle: list[list[float]],
               turn: list[list[float]], bone: list[list[float]], hip: list[list[float]], reach: list[float],
               dt: float, released: list[int]) -> float:
        """Touch down, lift off, the pelvis drop and the blend weights of one frame; `ankle`, `turn` and
        `hip` (per leg) are the world ankle, the foot's world rotation and the world hip before planting,
        `bone` the rest ankle-to-foot vector, `reach` each leg's length times stretch_limit. Returns the
        drop; `released` is filled in."""
        k = 1.0 - math.exp(-dt / LEAD_VELOCITY_TIME) if dt > 0 else 0.0
        for s in range(2):
            for c, axis in enumerate((0, 2)):
                x, v = ankle[s][axis], self.velocity[s][c]
                self.velocity[s][c] = v + k * ((x - self.last_ankle[s][c]) / dt - v) if dt > 0 else 0.0
                self.last_ankle[s][c] = x
        for s in range(2):
            p = contacts[s]
            down = p >= o.contact_off if self.held[s] else p >= o.contact_on
            if down and not self.held[s]:
                # From where the foot is shown now (mid-release too), lowered until its lowest sole point
                # is on the floor, and led along the model ankle's motion: the decode lags the true foot
                # into contact, so it lands further on than the frame it is first called down shows.
                w, anchor, (vx, vz) = ease(self.weight[s]), self.anchor[s], self.velocity[s]
                a = [ankle[s][i] + w * (anchor[i] - ankle[s][i]) for i in range(3)]
                q = nlerp(turn[s], self.turn[s], w)
                low = min(a[1] - SOLE_ANKLE, a[1] + rotate(q, bone[s])[1] - SOLE_FOOT)
                a = [a[0], a[1] - (low - floor), a[2]]
                lx, lz = o.touchdown_lead * vx, o.touchdown_lead * vz
                share = lead_share(a, [lx, lz], [hip[s][0], hip[s][1] - self.drop, hip[s][2]], reach[s])
                self.anchor[s] = [a[0] + share * lx, a[1], a[2] + share * lz]
                self.turn[s] = q
                self.held[s] = True
            elif not down and self.held[s]:
                self.held[s] = False
                released[s] = CONTACT
        # The body lowers as far as the planted legs need, up to max_pelvis_drop; a leg that needs more is
        # let go, and so is a foot the model's has moved more than max_slip away from.
        need_most = 0.0
        for s in range(2):
            if not self.held[s]:
                continue
            dx, dy, dz = (hip[s][i] - self.anchor[s][i] for i in range(3))
            r = math.hypot(dx, dz)
            need = max(0.0, dy - math.sqrt(reach[s] * reach[s] - r * r)) if r < reach[s] else math.inf
            slip = math.hypot(ankle[s][0] - self.anchor[s][0], ankle[s][2] - self.anchor[s][2])
            if need > o.max_pelvis_drop or slip > o.max_slip:
                self.held[s] = False
                released[s] = STRETCH if need > o.max_pelvis_drop else SLIP
            else:
                need_most = max(need_most, need)
        for s in range(2):
            if self.held[s]:
                self.weight[s] = 1.0
            else:
                self.weight[s] = max(0.0, self.weight[s] - dt / o.release_time) if o.release_time > 0 else 0.0
        self.drop, self.drop_speed = follow(self.drop, self.drop_speed, need_most, dt, o.drop_time)
        return self.drop


@dataclass
class _Prepared:
    """The batched first step of planting: rest joints, FK of the world pose, the world joints before
    planting, and what the per-frame decisions read of them (as lists)."""

    rest: Tensor  # (n,22,3)
    local: Tensor  # (n,22,3,3)
    joints: Tensor  # (n,22,3) FK, root at rest
    rots: Tensor  # (n,22,3,3)
    world: Tensor  # (n,22,3) joints + translation
    ankle: list  # (n,2,3) world ankles
    turn: list  # (n,2,4) each foot's world rotation (the ankle's), quaternion x, y, z, w
    bone: list  # (n,2,3) rest ankle-to-foot vectors
    hip: list  # (n,2,3) world hips
    reach: list  # (n,2)


def _prepare(skeleton: PlantSkeleton, o: FeetOptions, betas: Tensor, world_pose: Tensor,
             translation: Tensor) -> _Prepared:
    n = betas.shape[0]
    rest = skeleton.rest(betas)
    local = R.axis_angle_to_matrix(world_pose.reshape(n, NUM_JOINTS, 3))
    J, rots = kinematic_chain(rest, local)
    world = J + translation[:, None]
    hips, knees, ankles, feet = ([leg[k] for leg in LEGS] for k in range(4))
    reach = o.stretch_limit * ((rest[:, hips] - rest[:, knees]).norm(dim=-1)
                               + (rest[:, knees] - rest[:, ankles]).norm(dim=-1))
    return _Prepared(rest, local, J, rots, world, world[:, ankles].tolist(),
                     R.matrix_to_quaternion(rots[:, ankles]).tolist(),
                     (rest[:, feet] - rest[:, ankles]).tolist(), world[:, hips].tolist(), reach.tolist())


def _finish(prep: _Prepared, pose: Tensor, world_pose: Tensor, translation: Tensor, drop: Tensor,
            anchor: Tensor, turn: Tensor, weight: Tensor, floor: Tensor, soft: float) -> tuple[Tensor, ...]:
    """The batched last step: each leg's IK onto its goal (the held ankle and foot rotation, blended while
    released, lifted above the floor), the body raised where a sole point stays below the floor. Returns
    the pose, world pose, translation, world joints, global rotations and the floor lift."""
    n = pose.shape[0]
    J, rots, local = prep.joints, prep.rots, prep.local.clone()
    t = translation.clone()
    t[:, 1] -= drop
    pose = pose.clone().reshape(n, NUM_JOINTS, 3)
    world_pose = world_pose.clone().reshape(n, NUM_JOINTS, 3)
    # A straight leg has no bend plane of its own: the knee bends forward, the pelvis's +z.
    pole = rots[:, 0, :, 2]
    for s, (hip, knee, ankle, foot) in enumerate(LEGS):
        A = J[:, ankle] + t
        w = ease(weight[:, s])
        goal = A + w[:, None] * (anchor[:, s] - A)
        # The foot's world rotation: the held one, blended back to the model's while released.
        model_q = R.matrix_to_quaternion(rots[:, ankle])
        foot_rot = R.quaternion_to_matrix(nlerp_batched(model_q, turn[:, s], w))
        toe = (foot_rot @ (prep.rest[:, foot] - prep.rest[:, ankle])[..., None])[:, 1, 0]
        low = torch.minimum(goal[:, 1] - SOLE_ANKLE, goal[:, 1] + toe - SOLE_FOOT)
        goal[:, 1] += torch.where(low < floor, floor - low, 0.0)
        move = ((goal - A).norm(dim=-1) >= 1e-9) | (w > 0)
        H, K = J[:, hip] + t, J[:, knee] + t
        goal = eased_goal(H, goal, (K - H).norm(dim=-1) + (A - K).norm(dim=-1), soft)
        knee2, ankle2, _ = solve_two_bone(H, K, A, goal, pole)
        d_hip = rotation_between(_unit(K - H), _unit(knee2 - H))
        shin = (d_hip @ _unit(A - K)[..., None])[..., 0]
        d_knee = rotation_between(shin, _unit(ankle2 - knee2))
        rh = d_hip @ rots[:, hip]
        rk = d_knee @ d_hip @ rots[:, knee]
        # The foot takes its world rotation: the ankle's local rotation absorbs the leg's turn.
        new = {hip: rots[:, PARENTS[hip]].transpose(1, 2) @ rh, knee: rh.transpose(1, 2) @ rk,
               ankle: rk.transpose(1, 2) @ foot_rot}
        for j, m in new.items():
            aa = _round_f32(R.matrix_to_axis_angle(m))
            world_pose[:, j] = torch.where(move[:, None], aa, world_pose[:, j])
            pose[:, j] = torch.where(move[:, None], aa, pose[:, j])
            local[:, j] = torch.where(move[:, None, None], R.axis_angle_to_matrix(aa), local[:, j])
    J, rots = kinematic_chain(prep.rest, local)
    # Last resort, where a leg could not fold enough to lift its foot: raise the body.
    lift = (floor - (sole_heights(J, torch.zeros_like(floor)).min(-1).values + t[:, 1])).clamp_min(0.0)
    floor_lift = torch.where(lift > 1e-6, lift, 0.0)
    t[:, 1] += floor_lift
    return pose.reshape(n, POSE_DIM), world_pose.reshape(n, POSE_DIM), t, J + t[:, None], rots, floor_lift


class FootPlanter:
    """The per-stream state of planting for B streams: what each foot holds, the last frame's time and
    head. `floor` (B,) overrides options.floor_height per stream (each evaluation clip has its own)."""

    def __init__(self, skeleton: PlantSkeleton, streams: int, options: FeetOptions = FEET_DEFAULTS,
                 source: ContactSource | None = None, floor: Tensor | None = None) -> None:
        self.skeleton, self.options = skeleton, options
        self.source: ContactSource = KinematicContacts(streams) if source is None else source
        floor = torch.full((streams,), options.floor_height, dtype=F64) if floor is None else floor
        self.floor = _check("floor", torch.as_tensor(floor), (streams,))
        self.streams = [_Stream() for _ in range(streams)]

    def reset(self, mask: Tensor | None = None) -> None:
        """Lets go of both feet of the `mask` streams (all when None) at their next frame, which starts
        afresh and reports restart RESET."""
        mask = torch.ones(len(self.streams), dtype=torch.bool) if mask is None else mask.to(torch.bool)
        for k in torch.nonzero(mask).flatten().tolist():
            self.streams[k].reset()
        self.source.reset(mask)

    def plant(self, betas: Tensor, pose: Tensor, world_pose: Tensor, translation: Tensor, joints: Tensor,
              time: Tensor, head: Tensor, contacts: Tensor | None = None) -> PlantedFrame:
        """One frame of every stream: betas (B,10), the solved pose (B,66; local axis-angle, canonical
        root) and world pose (B,66; the root turned into the world), the world translation (B,3) and joints
        (B,22,3) before planting, time (B,) s on the stream's clock, the world head position (B,3), and
        the contacts (B,2) or None for the source's estimate."""
        o, b = self.options, len(self.streams)
        betas = _check("betas", betas, (b, NUM_BETAS))
        pose = _check("pose", pose, (b, POSE_DIM))
        world_pose = _check("world_pose", world_pose, (b, POSE_DIM))
        translation = _check("translation", translation, (b, 3))
        joints = _check("joints", joints, (b, NUM_JOINTS, 3))
        time = _check("time", time, (b,))
        head = _check("head", head, (b, 3))
        if contacts is not None:
            contacts = _check("contacts", contacts, (b, 2))

        starts = [s.begin(o, t, h)
                  for s, t, h in zip(self.streams, time.tolist(), head.tolist(), strict=True)]
        restart = torch.tensor([r for r, _, _ in starts])
        if contacts is None:
            contacts = _check("contacts", self.source.estimate(joints, time, self.floor, restart > 0), (b, 2))
        prep = _prepare(self.skeleton, o, betas, world_pose, translation)
        c, floor = contacts.tolist(), self.floor.tolist()
        drop = [s.decide(o, floor[k], c[k], prep.ankle[k], prep.turn[k], prep.bone[k], prep.hip[k],
                         prep.reach[k], dt, rel)
                for k, (s, (_, dt, rel)) in enumerate(zip(self.streams, starts, strict=True))]
        anchor = torch.tensor([s.anchor for s in self.streams], dtype=F64)
        turn = torch.tensor([s.turn for s in self.streams], dtype=F64)
        weight = torch.tensor([s.weight for s in self.streams], dtype=F64)
        pose, world_pose, t, joints_out, rots, lift = _finish(
            prep, pose, world_pose, translation, torch.tensor(drop, dtype=F64), anchor, turn, weight,
            self.floor, o.soft_reach)
        report = PlantReport(contacts.clone(), torch.tensor([s.held for s in self.streams]), weight,
                             torch.tensor([rel for _, _, rel in starts]), torch.tensor(drop, dtype=F64), lift,
                             restart)
        return PlantedFrame(pose, world_pose, t, joints_out, rots, report)


def _unit(v: Tensor) -> Tensor:
    return v / v.norm(dim=-1, keepdim=True).clamp_min(1e-12)


@dataclass
class PlantedClips:
    """`plant_clips` output, one row per input frame (float64)."""

    pose: Tensor  # (N,66)
    world_pose: Tensor  # (N,66)
    translation: Tensor  # (N,3)
    joints: Tensor  # (N,22,3) world
    contacts: Tensor  # (N,2)
    planted: Tensor  # (N,2) bool
    released: Tensor  # (N,2) int
    pelvis_drop: Tensor  # (N,)
    floor_lift: Tensor  # (N,)


def stream_starts(stream: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start row and length of each run of equal `stream` ids (rows of a stream are contiguous)."""
    stream = np.asarray(stream)
    starts = np.r_[0, np.flatnonzero(stream[1:] != stream[:-1]) + 1] if len(stream) else np.zeros(0, int)
    return starts.astype(np.int64), np.diff(np.r_[starts, len(stream)]).astype(np.int64)


CHUNK = 8192  # frames through the batched steps at once


def plant_clips(skeleton: PlantSkeleton, stream: np.ndarray, betas: Tensor, pose: Tensor, world_pose: Tensor,
                translation: Tensor, time: Tensor, head: Tensor, floor: Tensor,
                contacts: Tensor | None = None, options: FeetOptions = FEET_DEFAULTS) -> PlantedClips:
    """Every stream of N frames planted as the library plants a solve() stream. `stream` (N,) says which
    stream each row belongs to (its rows contiguous, in time order); per row: betas (N,10), pose and world
    pose (N,66), world translation (N,3), time (N,) s, world head (N,3), floor (N,) world height (a
    stream's first row's is used), contacts (N,2) or None for KinematicContacts on the joints before
    planting (FK plus translation)."""
    n, o = len(stream), options
    stream = np.asarray(stream)
    first = np.r_[True, stream[1:] != stream[:-1]] if n else np.zeros(0, dtype=bool)
    floor_of = np.maximum.accumulate(np.where(first, np.arange(n), 0)) if n else np.zeros(0, dtype=int)
    floors = floor.to(F64)[torch.as_tensor(floor_of)]
    out = PlantedClips(torch.zeros(n, POSE_DIM, dtype=F64), torch.zeros(n, POSE_DIM, dtype=F64),
                       torch.zeros(n, 3, dtype=F64), torch.zeros(n, NUM_JOINTS, 3, dtype=F64),
                       torch.zeros(n, 2, dtype=F64), torch.zeros(n, 2, dtype=torch.bool),
                       torch.zeros(n, 2, dtype=torch.long), torch.zeros(n, dtype=F64),
                       torch.zeros(n, dtype=F64))
    state, kin = _Stream(), _KinematicStream(KINEMATIC_CONTACT_DEFAULTS)
    times, heads, fl = time.to(F64).tolist(), head.to(F64).tolist(), floors.tolist()
    given = None if contacts is None else contacts.to(F64).tolist()
    for lo in range(0, n, CHUNK):
        hi = min(lo + CHUNK, n)
        rows = slice(lo, hi)
        prep = _prepare(skeleton, o, betas[rows].to(F64), world_pose[rows].to(F64), translation[rows].to(F64))
        world = None if given is not None else prep.world.tolist()
        drop, anchor, turn, weight, seen, held, rel = [0.0] * (hi - lo), [], [], [], [], [], []
        for i in range(lo, hi):
            k = i - lo
            if first[i]:
                state, kin = _Stream(), _KinematicStream(KINEMATIC_CONTACT_DEFAULTS)
            restart, dt, released = state.begin(o, times[i], heads[i])
            c = given[i] if given is not None else kin.estimate(world[k], times[i], fl[i], restart > 0)
            drop[k] = state.decide(o, fl[i], c, prep.ankle[k], prep.turn[k], prep.bone[k], prep.hip[k],
                                   prep.reach[k], dt, released)
            anchor.append([list(a) for a in state.anchor])
            turn.append([list(q) for q in state.turn])
            weight.append(list(state.weight))
            seen.append(c)
            held.append(list(state.held))
            rel.append(released)
        out.contacts[rows], out.planted[rows] = torch.tensor(seen, dtype=F64), torch.tensor(held)
        out.released[rows] = torch.tensor(rel)
        d = torch.tensor(drop, dtype=F64)
        r = _finish(prep, pose[rows].to(F64), world_pose[rows].to(F64), translation[rows].to(F64), d,
                    torch.tensor(anchor, dtype=F64), torch.tensor(turn, dtype=F64),
                    torch.tensor(weight, dtype=F64), floors[rows], o.soft_reach)
        out.pose[rows], out.world_pose[rows], out.translation[rows], out.joints[rows] = r[0], r[1], r[2], r[3]
        out.pelvis_drop[rows], out.floor_lift[rows] = d, r[5]
    return out
