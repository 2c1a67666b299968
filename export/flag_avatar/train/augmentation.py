"""The augmentation glue: mirroring and betas resampling (`flag_avatar.data.augment`) applied to batches,
and the per-row draws shared by the two frames of a pair."""

from __future__ import annotations

from typing import Any, Protocol

import torch
from torch import Tensor

from flag_avatar.model.config import TrainConfig

from .device_augmentation import DeviceAugment


def hand_drop(b: int, p: float, g: torch.Generator) -> Tensor:
    return (torch.rand(b, 2, generator=g) >= p).float()


class Augment(Protocol):
    def __call__(self, batch: dict[str, Tensor], g: torch.Generator,
                 pairs: bool = False) -> dict[str, Tensor]: ...


def per_pair(x: Tensor, pairs: bool) -> Tensor:
    """Per-row draws for a batch of pairs (`Data.batch(pairs=True)`): the second half repeats the first,
    so both frames of a pair get the same body, mirroring, hand visibility and LRA mask (the headset
    simulation of their windows is drawn per frame)."""
    if not pairs:
        return x
    h = x.shape[0] // 2
    return torch.cat([x[:h], x[:h]])


def make_augment(body: Any, tc: TrainConfig) -> Augment | None:
    """Mirroring and betas resampling from `flag_avatar.data.augment`, then (with aug_device_p) the
    device-realistic input of `device_augmentation`, applied to random shares of each batch (drawn from
    the step's generator, so resume stays exact) to whichever dataset fields the batch holds; None
    without that module."""
    try:
        from flag_avatar.data import augment as aug  # noqa: PLC0415 - optional at import time
    except ImportError:
        return None
    reposer = aug.Reposer(body)
    device_aug = DeviceAugment(body, tc) if tc.aug_device_p > 0 else None

    def pick(b: int, p: float, g: torch.Generator, device: torch.device, pairs: bool) -> Tensor:
        return per_pair(torch.rand(b, generator=g) < p, pairs).nonzero().squeeze(1).to(device)

    def apply(batch: dict[str, Tensor], g: torch.Generator, pairs: bool = False) -> dict[str, Tensor]:
        out = dict(batch)
        b, device = out["pose"].shape[0], out["pose"].device
        idx = pick(b, tc.aug_betas_p, g, device, pairs)
        if idx.numel():
            # pick() lists a pair's first frames, then the same pairs' second frames.
            new_betas = aug.sample_betas(idx.numel() // 2 if pairs else idx.numel(), g).to(device)
            new_betas = torch.cat([new_betas, new_betas]) if pairs else new_betas
            fresh = reposer(out["pose"][idx], out["trans"][idx], out["betas"][idx], new_betas)
            out.update({k: out[k].index_copy(0, idx, v) for k, v in fresh.items() if k in out})
            if "win_obs" in out:
                # Every frame of the window re-posed on the same new body, each in its own canonical frame.
                t = out["win_obs"].shape[1]
                flat = reposer(out["win_pose"][idx].flatten(0, 1), out["win_trans"][idx].flatten(0, 1),
                               out["win_betas"][idx].flatten(0, 1), new_betas.repeat_interleave(t, 0))
                out["win_obs"] = out["win_obs"].index_copy(0, idx, flat["obs"].unflatten(0, (-1, t)))
        idx = pick(b, tc.aug_mirror_p, g, device, pairs)
        if idx.numel():
            fields = ("pose", "trans", "betas", "joints", "joint_rot6d", "obs")
            sub = {k: out[k][idx] for k in fields if k in out}
            mirrored = aug.mirror(sub, body.rest_joints(sub["betas"])[:, 0])
            out.update({k: out[k].index_copy(0, idx, v) for k, v in mirrored.items()})
            if "win_obs" in out:
                # Mirroring the world (x -> -x) mirrors every canonical frame: yaw -> -yaw, origin x -> -x.
                w = out["win_obs"][idx]
                flipped = aug.mirror_obs(w.flatten(0, 1)).unflatten(0, w.shape[:2])
                out["win_obs"] = out["win_obs"].index_copy(0, idx, flipped)
                out["win_yaw"] = out["win_yaw"].index_copy(0, idx, -out["win_yaw"][idx])
                flip = torch.tensor([-1.0, 1.0, 1.0], device=device)
                out["win_origin"] = out["win_origin"].index_copy(0, idx, out["win_origin"][idx] * flip)
        if device_aug is not None:
            out = device_aug(out, g, pick(b, tc.aug_device_p, g, device, pairs))
        return out

    return apply


