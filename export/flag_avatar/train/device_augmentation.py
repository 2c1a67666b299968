"""Device-realistic augmentation: a share of each batch reaches the model as a headset would deliver it
(flag_avatar.device.generator's controllers scenario, in closed form on the canonical observations):
controller hold errors on the wrists (a per-sequence grip error through the library's grip table, the
same over a window), the default viewer offset's residual on the head (per sequence), white tracking
noise on every slot, and the condition's betas from a height calibration (the true height with a
calibration error, the other betas unknown) while the targets keep the true body."""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import Tensor

from flag_avatar import rotations as R
from flag_avatar.device.calibration import MAX_HEIGHT_BETA, height_mapping
from flag_avatar.device.generator import CONTROLLERS
from flag_avatar.device.xr import GRIP_GEOMETRY, WEBXR_ROTATIONS, grip_offset
from flag_avatar.model.config import TrainConfig

HEAD_RESIDUAL_MM = 4.0  # the height-scaled viewer offset against a body's own eyes (within 5 mm)


def _rotations(n: int, deg: float, g: torch.Generator) -> Tensor:
    """(n,3,3) rotations about random axes by normal angles of `deg` standard deviation."""
    axis = torch.randn(n, 3, generator=g, dtype=torch.float64)
    axis = axis / axis.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    angle = torch.randn(n, 1, generator=g, dtype=torch.float64) * math.radians(deg)
    return R.axis_angle_to_matrix(axis * angle)


class DeviceAugment:
    """Perturbs `obs` (B,3,9) and `win_obs` (B,T,3,9) of the chosen rows and sets `cond_betas` (B,10)."""

    def __init__(self, body: Any, tc: TrainConfig) -> None:
        self.p, self.scale = tc.aug_device_p, tc.aug_device_scale
        self.hold_scale, self.height_cm = tc.aug_hold_scale, tc.aug_height_cm
        self.h0, coef = height_mapping(body)
        self.coef = torch.as_tensor(coef, dtype=torch.float64)
        geometry = GRIP_GEOMETRY[CONTROLLERS.profile]
        # Per hand: W (joint frame in the wrist space), M (wrist space in grip coordinates), o (the wrist in
        # grip coordinates).
        self.hands = []
        for hand in ("left", "right"):
            m, o = grip_offset(geometry, hand)
            as64 = (torch.as_tensor(x, dtype=torch.float64) for x in (WEBXR_ROTATIONS[hand], m, o))
            self.hands.append(tuple(as64))

    def __call__(self, batch: dict[str, Tensor], g: torch.Generator, rows: Tensor) -> dict[str, Tensor]:
        out = dict(batch)
        out["cond_betas"] = out["betas"].clone()
        n = int(rows.numel())
        if n == 0:
            return out
        s, sc = self.scale, CONTROLLERS
        hold_s = s * self.hold_scale
        device, dtype = out["obs"].device, out["obs"].dtype
        # Per sequence: each hand's hold error as a wrist-frame transform, the head's offset residual.
        hold = []
        for w, m, o in self.hands:
            h_r = _rotations(n, sc.hold_deg * hold_s, g)
            h_t = torch.randn(n, 3, generator=g, dtype=torch.float64) * sc.hold_cm * hold_s / 100.0
            a = w.T @ m.T  # grip coordinates -> joint coordinates
            rot = a @ h_r @ a.transpose(-1, -2)
            shift = torch.einsum("ij,nj->ni", a, h_t + torch.einsum("nij,j->ni", h_r, o) - o)
            hold.append((rot, shift))
        residual = torch.randn(n, 3, generator=g, dtype=torch.float64) * HEAD_RESIDUAL_MM * s / 1000.0
        noise_mm = torch.tensor([sc.head_noise_mm, sc.hand_noise_mm, sc.hand_noise_mm], dtype=torch.float64)
        noise_mm = noise_mm * s

        def perturb(obs: Tensor, per: int) -> Tensor:
            """obs (n*per,3,9) of the chosen rows (`per` slots each)."""
            k = obs.shape[0]
            rot = R.rot6d_to_matrix(obs[..., :6].double())
            pos = obs[..., 6:9].double().clone()
            rep = lambda t: t.repeat_interleave(per, 0)  # noqa: E731
            pos[:, 0] += torch.einsum("nij,nj->ni", rot[:, 0], rep(residual))
            for k_hand, (h_rot, h_shift) in enumerate(hold):
                j = 1 + k_hand
                pos[:, j] += torch.einsum("nij,nj->ni", rot[:, j], rep(h_shift))
                rot[:, j] = rot[:, j] @ rep(h_rot)
            pos += torch.randn(k, 3, 3, generator=g, dtype=torch.float64) * noise_mm[None, :, None] / 1000.0
            rot = rot @ _rotations(k * 3, sc.noise_deg * s, g).reshape(k, 3, 3, 3)
            return torch.cat([R.matrix_to_rot6d(rot), pos], -1).to(dtype)

        idx = rows.to(device)
        out["obs"] = out["obs"].index_copy(0, idx, perturb(out["obs"][idx].cpu(), 1).to(device))
        if "win_obs" in out:
            w = out["win_obs"][idx]
            t = w.shape[1]
            flat = perturb(w.flatten(0, 1).cpu(), t).to(device)
            out["win_obs"] = out["win_obs"].index_copy(0, idx, flat.unflatten(0, (n, t)))
        # The condition's body: a calibrated height, the other betas unknown.
        true = out["betas"][idx].double().cpu()
        height = self.h0 + true @ self.coef
        height = height + torch.randn(n, generator=g, dtype=torch.float64) * self.height_cm * s / 100.0
        cond = torch.zeros_like(true)
        cond[:, 0] = ((height - self.h0) / self.coef[0]).clamp(-MAX_HEIGHT_BETA, MAX_HEIGHT_BETA)
        out["cond_betas"] = out["cond_betas"].index_copy(0, idx, cond.to(out["betas"].dtype).to(device))
        return out
