"""The temporal condition: the observations of the last T frames, expressed in the current frame's
canonical frame, read by a small causal convolution.

Slot T - 1 of a window is frame t itself, slot k is frame t - (T - 1 - k); nothing after t exists in a
window, so the condition is causal by construction. Slots before the history starts (the first frames
of a clip, or after a reset) hold the oldest slot's values with `valid` = 0. The library fills its
windows the same way from the caller's timestamps (web/src/temporal).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .config import TemporalConfig

OBS_FEATS = 27  # 3 rows x (6D rotation + position)
SLOT_FEATS = 2 * OBS_FEATS + 3  # observation, velocity, hand flags, valid


@dataclass
class Window:
    obs: Tensor  # (B,T,3,9) head, left wrist, right wrist of each slot, in frame t's canonical frame
    visible: Tensor  # (B,T,2) hand flags per slot
    valid: Tensor  # (B,T) 1 where the slot holds tracking, 0 for padding before the history starts


def clip_starts(clip_id: Tensor) -> Tensor:
    """(N,) the first row of every row's clip. Rows of a clip are its consecutive frames, in order."""
    n = clip_id.shape[0]
    first = torch.ones(n, dtype=torch.bool)
    first[1:] = clip_id[1:] != clip_id[:-1]
    idx = torch.arange(n)
    return torch.cummax(torch.where(first, idx, torch.zeros_like(idx)), 0).values


def window_rows(rows: Tensor, starts: Tensor, window: int) -> tuple[Tensor, Tensor]:
    """(B,) rows -> (B,T) rows of their windows (clamped to the clip's first frame) and (B,T) valid."""
    back = torch.arange(window - 1, -1, -1, device=rows.device)
    r = rows.unsqueeze(1) - back
    first = starts[rows].unsqueeze(1)
    return torch.maximum(r, first), r >= first


def yaw_matrix(yaw: Tensor) -> Tensor:
    """(...,) -> (..., 3, 3) rotations about +Y (the same as flag_avatar.data.motion.yaw_rotation)."""
    c, s = torch.cos(yaw), torch.sin(yaw)
    o, i = torch.zeros_like(yaw), torch.ones_like(yaw)
    return torch.stack([c, o, s, o, i, o, -s, o, c], dim=-1).reshape(*yaw.shape, 3, 3)


def to_current_frame(obs: Tensor, yaw: Tensor, origin: Tensor) -> Tensor:
    """Rows of each slot in its own canonical frame -> in the last slot's.

    obs (B,T,3,9), yaw (B,T), origin (B,T,3) as stored per frame (world = Ry(yaw) x + origin).
    """
    rel = yaw_matrix(yaw - yaw[:, -1:]).unsqueeze(2)  # (B,T,1,3,3): Ry(-yaw_t) Ry(yaw_s)
    back = yaw_matrix(-yaw[:, -1])  # (B,3,3)
    shift = torch.einsum("bij,btj->bti", back, origin - origin[:, -1:])
    c1, c2, p = obs[..., 0:3], obs[..., 3:6], obs[..., 6:9]

    def rot(v: Tensor) -> Tensor:
        return (rel @ v.unsqueeze(-1)).squeeze(-1)

    return torch.cat([rot(c1), rot(c2), rot(p) + shift.unsqueeze(2)], dim=-1)


def fill_missing(values: Tensor, received: Tensor) -> tuple[Tensor, Tensor]:
    """Slots not received take the linear interpolation of the nearest received slots around them;
    those before the first received slot hold it and become invalid. The last slot must be received.

    values (B,T,...) and received (B,T) -> (filled values, (B,T) bool: after the first received slot).
    """
    b, t = received.shape
    k = torch.arange(t, device=values.device).expand(b, t)
    prev = torch.cummax(torch.where(received, k, torch.full_like(k, -1)), 1).values
    nxt = torch.cummin(torch.where(received, k, torch.full_like(k, t)).flip(1), 1).values.flip(1)
    has_prev = prev >= 0
    p = torch.where(has_prev, prev, nxt)
    w = torch.where(has_prev & (nxt > prev), (k - p).to(values.dtype) / (nxt - p).clamp_min(1), 0.0)
    shape = (b, t) + (1,) * (values.dim() - 2)
    vp = values.gather(1, p.reshape(shape).expand_as(values))
    vn = values.gather(1, nxt.reshape(shape).expand_as(values))
    return vp + w.reshape(shape) * (vn - vp), has_prev


def fill_visibility(visible: Tensor, received: Tensor) -> Tensor:
    """Hand flags of filled slots: tracked only where both received neighbours tracked the hand."""
    filled, _ = fill_missing(visible, received)
    return (filled > 1.0 - 1e-6).to(visible.dtype)


def simulate_tracking(window: Window, cfg: TemporalConfig, g: torch.Generator) -> Window:
    """A window as a headset would feed it: a share from slower trackers (15 or 10 Hz at a 30 Hz model),
    dropped slots and short histories, all filled like the library fills them."""
    b, t = window.valid.shape
    dev = window.obs.device
    k = torch.arange(t)
    received = torch.ones(b, t, dtype=torch.bool)
    slow = torch.rand(b, generator=g) < cfg.aug_rate_p
    stride = torch.randint(2, 4, (b,), generator=g)
    on_grid = ((t - 1 - k).unsqueeze(0) % stride.unsqueeze(1)) == 0
    received &= ~slow.unsqueeze(1) | on_grid
    received &= torch.rand(b, t, generator=g) >= cfg.aug_drop_p
    received[:, -1] = True
    cold = torch.rand(b, generator=g) < cfg.aug_cold_p
    length = torch.randint(1, t + 1, (b,), generator=g)
    keep = ~cold.unsqueeze(1) | (k.unsqueeze(0) >= t - length.unsqueeze(1))
    received = (received & keep).to(dev)
    # Padding before a clip's first frame is not tracking either.
    received &= window.valid > 0.5
    received[:, -1] = True
    obs, valid = fill_missing(window.obs, received)
    visible = fill_visibility(window.visible, received)
    return Window(obs, visible, valid.to(window.obs.dtype))


def hide_hands(visible_now: Tensor, t: int, p_gap: float, g: torch.Generator) -> Tensor:
    """(B,2) flags of the current frame -> (B,T,2) per slot: a hand hidden now was lost at a random
    earlier slot; a hand tracked now had a gap of random length inside the window with prob p_gap."""
    b = visible_now.shape[0]
    k = torch.arange(t).view(1, t, 1)
    lost_at = torch.randint(0, t, (b, 1, 2), generator=g)
    hidden_tail = (k >= lost_at) & (visible_now.cpu() < 0.5).unsqueeze(1)
    gap = (torch.rand(b, 1, 2, generator=g) < p_gap) & (visible_now.cpu() > 0.5).unsqueeze(1)
    start = torch.randint(0, max(1, t - 1), (b, 1, 2), generator=g)
    length = torch.randint(1, max(2, t // 2), (b, 1, 2), generator=g)
    in_gap = gap & (k >= start) & (k < (start + length).clamp_max(t - 1))
    return (~(hidden_tail | in_gap)).to(visible_now.dtype).to(visible_now.device)


def receptive_dilations(window: int, kernel: int) -> list[int]:
    dil, field, d = [], 1, 1
    while field < window:
        dil.append(d)
        field += (kernel - 1) * d
        d *= 2
    return dil


class TemporalEncoder(nn.Module):
    """(B,T) slots -> (B,features): per-slot features (normalised rows, their velocities, flags), a stack
    of left-padded dilated convolutions (slot k reads slots <= k), the last slot's output."""

    def __init__(self, cfg: TemporalConfig) -> None:
        super().__init__()
        if cfg.window < 2:
            raise ValueError(f"temporal.window: a temporal encoder needs at least 2 frames, got {cfg.window}")
        self.cfg = cfg
        self.register_buffer("mean", torch.zeros(2 * OBS_FEATS))
        self.register_buffer("std", torch.ones(2 * OBS_FEATS))
        self.inp = nn.Linear(SLOT_FEATS, cfg.hidden)
        self.dilations = receptive_dilations(cfg.window, cfg.kernel)
        self.convs = nn.ModuleList(
            [nn.Conv1d(cfg.hidden, cfg.hidden, cfg.kernel, dilation=d) for d in self.dilations])
        self.out = nn.Sequential(nn.LayerNorm(cfg.hidden), nn.Linear(cfg.hidden, cfg.features))

    def raw_features(self, w: Window) -> tuple[Tensor, Tensor]:
        """(B,T,54) rows and velocities (m/s, 1/s) and the (B,T,54) mask of the entries that exist."""
        rows = torch.cat([torch.ones_like(w.visible[..., :1]), w.visible], dim=-1) > 0.5  # (B,T,3)
        rows = rows & (w.valid > 0.5).unsqueeze(-1)
        obs = torch.where(rows.unsqueeze(-1), w.obs, torch.zeros_like(w.obs))
        # Slot 0 has no predecessor: its velocity is 0 and flagged missing.
        vel = torch.cat([torch.zeros_like(obs[:, :1]), (obs[:, 1:] - obs[:, :-1]) * self.cfg.rate], dim=1)
        both = torch.cat([torch.zeros_like(rows[:, :1]), rows[:, 1:] & rows[:, :-1]], dim=1)
        vel = torch.where(both.unsqueeze(-1), vel, torch.zeros_like(vel))
        feats = torch.cat([obs.flatten(2), vel.flatten(2)], dim=-1)
        mask = torch.cat([rows.unsqueeze(-1).expand(*rows.shape, 9).flatten(2),
                          both.unsqueeze(-1).expand(*both.shape, 9).flatten(2)], dim=-1)
        return feats, mask

    @torch.no_grad()
    def fit_stats(self, w: Window) -> None:
        feats, mask = self.raw_features(w)
        m = mask.to(feats.dtype)
        n = m.sum((0, 1)).clamp_min(1.0)
        mean = (feats * m).sum((0, 1)) / n
        var = (((feats - mean) ** 2) * m).sum((0, 1)) / n
        self.mean.copy_(mean)
        self.std.copy_(var.sqrt().clamp_min(1e-2))

    def forward(self, w: Window) -> Tensor:
        feats, mask = self.raw_features(w)
        x = torch.where(mask, (feats - self.mean) / self.std, torch.zeros_like(feats))
        x = torch.cat([x, w.visible, w.valid.unsqueeze(-1)], dim=-1)
        h = self.inp(x).transpose(1, 2)  # (B,H,T)
        for conv, d in zip(self.convs, self.dilations, strict=True):
            h = h + F.gelu(conv(F.pad(h, ((self.cfg.kernel - 1) * d, 0))))
        return self.out(h[:, :, -1])
