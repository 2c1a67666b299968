"""The planter's blends and reaches (flag_avatar.feet.plant's, as planter.ts's helpers): the release
blend's easing, the crouch's critically damped follow, the leg's eased reach, the touchdown lead's share,
and quaternion blends."""

from __future__ import annotations

import math
from typing import TypeVar

import torch
from torch import Tensor

_W = TypeVar("_W", float, Tensor)


def ease(w: _W) -> _W:
    """The blend's share of the held position at weight w in [0, 1] (smoothstep: no jump in speed at either
    end of a release)."""
    return w * w * (3 - 2 * w)


def follow(x: float, v: float, target: float, dt: float, time: float) -> tuple[float, float]:
    """x and its speed v a step dt further on a critically damped approach to `target` with time constant
    `time` (at once where either is 0): the crouch follows what the legs need without a jump in height or
    speed, which every joint of the body would carry."""
    if not dt > 0 or not time > 0:
        return target, 0.0
    w = 2.0 / time
    k = w * dt
    decay = 1.0 / (1.0 + k + 0.48 * k * k + 0.235 * k * k * k)  # exp(-k), as the usual smooth-damp step
    change = x - target
    step = (v + w * change) * dt
    return target + (change + step) * decay, (v - w * step) * decay


def eased_goal(hip: Tensor, goal: Tensor, length: Tensor, soft: float) -> Tensor:
    """The goal (n,3) a leg of `length` (n,) from `hip` (n,3) is aimed at: as given within soft * length,
    beyond that drawn in so the reach approaches the full length ever more slowly. A knee near full
    extension swings far for a millimetre of hip motion; this keeps it from snapping."""
    if not soft < 1:
        return goal
    v = goal - hip
    d = v.norm(dim=-1)
    start = soft * length
    room = length - start
    eased = torch.where(d > start, start + room * (1 - torch.exp(-(d - start) / room)), d)
    return hip + v * (eased / d.clamp_min(1e-12))[:, None]


def lead_share(anchor: list[float], lead: list[float], hip: list[float], reach: float) -> float:
    """How much of the horizontal `lead` (x, z) a touching-down foot at `anchor` takes: all of it, or as
    much as keeps it within `reach` of the hip (lowered by the crouch so far), none where it is already
    beyond. A lead the leg cannot reach would wait on the crouch, and the foot would slide meanwhile."""
    dx, dy, dz = (anchor[i] - hip[i] for i in range(3))
    lx, lz = lead
    far = dx * dx + dy * dy + dz * dz - reach * reach
    ll = lx * lx + lz * lz
    if not ll > 0:
        return 1.0
    if far >= 0:
        return 0.0
    dl = dx * lx + dz * lz
    return min(1.0, (-dl + math.sqrt(dl * dl - ll * far)) / ll)


def nlerp(a: list[float], b: list[float], s: float) -> list[float]:
    """Unit quaternion (x, y, z, w) a share s of the way from a to b (normalised lerp, the short way)."""
    sign = -1.0 if a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] < 0 else 1.0
    q = [(1 - s) * a[i] + s * sign * b[i] for i in range(4)]
    n = math.hypot(*q) or 1.0
    return [v / n for v in q]


def rotate(q: list[float], v: list[float]) -> list[float]:
    """v turned by the unit quaternion q (math/quat.ts's quatRotate)."""
    x, y, z, w = q
    tx, ty, tz = 2 * (y * v[2] - z * v[1]), 2 * (z * v[0] - x * v[2]), 2 * (x * v[1] - y * v[0])
    return [v[0] + w * tx + y * tz - z * ty, v[1] + w * ty + z * tx - x * tz, v[2] + w * tz + x * ty - y * tx]


def nlerp_batched(a: Tensor, b: Tensor, s: Tensor) -> Tensor:
    """`nlerp` batched: (n,4) quaternions, (n,) shares."""
    sign = torch.where((a * b).sum(-1, keepdim=True) < 0, -1.0, 1.0)
    q = (1 - s[:, None]) * a + s[:, None] * sign * b
    return q / q.norm(dim=-1, keepdim=True).clamp_min(1e-300)
