"""Loading the training splits (`.cache/dataset/{train,val,test}.npz`) into tensors, with clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from flag_avatar.data.dataset import SCHEMA

# Per-frame shapes of the fields training reads, from the dataset's own schema.
FIELDS: dict[str, tuple[int, ...]] = {
    k: SCHEMA[k][1] for k in ("pose", "trans", "betas", "obs", "joints", "joint_rot6d")
}


class DatasetError(ValueError):
    """A dataset file that is missing or malformed; the message names the file and the field."""


# What a temporal model needs besides: where each clip starts and how each frame's canonical frame sits.
WINDOW_FIELDS: dict[str, tuple[int, ...]] = {k: SCHEMA[k][1] for k in ("clip_id", "frame", "yaw", "origin")}


def load_split(root: Path, split: str, windows: bool = False) -> dict[str, Tensor]:
    """The training fields of a split as float32 tensors (clip_id, yaw and origin too with `windows`)."""
    path = Path(root) / f"{split}.npz"
    if not path.exists():
        raise DatasetError(f"{path}: not found (build the dataset first, or pass --data)")
    out: dict[str, Tensor] = {}
    n: int | None = None
    wanted = {**FIELDS, **WINDOW_FIELDS} if windows else FIELDS
    with np.load(path, allow_pickle=False) as z:
        for name, shape in wanted.items():
            if name not in z.files:
                raise DatasetError(f"{path}: field '{name}' is missing")
            a = z[name]
            if a.shape[1:] != shape:
                raise DatasetError(f"{path}: field '{name}' has shape {a.shape}, expected (N, {shape})")
            if n is None:
                n = a.shape[0]
            elif a.shape[0] != n:
                raise DatasetError(f"{path}: field '{name}' has {a.shape[0]} rows, 'pose' has {n}")
            if name in ("clip_id", "frame"):
                out[name] = torch.from_numpy(a.astype(np.int64))
                continue
            a = a.astype(np.float32, copy=False)
            if not np.isfinite(a).all():
                raise DatasetError(f"{path}: field '{name}' has non-finite values")
            out[name] = torch.from_numpy(np.ascontiguousarray(a))
    if not n:
        raise DatasetError(f"{path}: no frames")
    if windows:
        same = out["clip_id"][1:] == out["clip_id"][:-1]
        gaps = same & (out["frame"][1:] - out["frame"][:-1] != 1)
        if bool(gaps.any()):
            row = int(gaps.nonzero()[0, 0]) + 1
            raise DatasetError(f"{path}: row {row}: frames of a clip must be consecutive for windows")
    return out


def frame_sources(root: Path, split: str) -> Tensor:
    """(N,) int64 source id of every frame of a split, in the order `load_split` returns them."""
    path = Path(root) / f"{split}.npz"
    with np.load(path, allow_pickle=False) as z:
        if "source" not in z.files:
            raise DatasetError(f"{path}: field 'source' is missing")
        return torch.from_numpy(z["source"].astype(np.int64))


def source_weights(source: Tensor, balance: float) -> Tensor:
    """Per-frame sampling weights (frames of the frame's source)^-balance: 0 uniform over frames,
    1 uniform over sources."""
    src = source.long()
    return src.bincount().double().pow(-balance)[src]


def joint_features(split: dict[str, Tensor]) -> Tensor:
    """(N,22,9): per-joint 6D global rotation + canonical position (the LRA's token features)."""
    return torch.cat([split["joint_rot6d"], split["joints"]], dim=-1)
