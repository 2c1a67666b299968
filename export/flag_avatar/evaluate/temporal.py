"""Temporal methods on the evaluation frames: each frame's window comes from the whole split (the frames
before it in its clip, as a stream delivers them), so a selection of frames still sees its history."""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from flag_avatar.baselines.temporal import TemporalRegressor
from flag_avatar.evaluate.data import Split
from flag_avatar.evaluate.flag import full_visibility
from flag_avatar.evaluate.methods import Prediction, timed
from flag_avatar.model.flag import FlagModel
from flag_avatar.model.temporal import Window, clip_starts, to_current_frame, window_rows


def split_windows(full: Split, indices: np.ndarray, window: int) -> Window:
    """Windows (all slots tracked, both hands) ending at `indices` of `full` (sorted by clip, frame)."""
    if full.yaw is None or full.origin is None:
        raise ValueError(f"{full.path}: a temporal model needs the split's 'yaw' and 'origin' fields")
    starts = clip_starts(torch.as_tensor(full.clip_id))
    rows, valid = window_rows(torch.as_tensor(indices, dtype=torch.long), starts, window)
    obs = to_current_frame(full.obs[rows], full.yaw[rows], full.origin[rows])
    return Window(obs, torch.ones(*rows.shape, 2), valid.to(obs.dtype))


def _batched_windows(fn: object, window: Window, *tensors: Tensor, batch: int = 2048) -> Tensor:
    outs = []
    n = window.obs.shape[0]
    for lo in range(0, n, batch):
        sl = slice(lo, lo + batch)
        outs.append(fn(window[sl], *(t[sl] for t in tensors)))  # type: ignore[operator]
    return torch.cat(outs)


def predict_flag_temporal(model: FlagModel, full: Split, split: Split, indices: np.ndarray,
                          mode: str = "mu") -> Prediction:
    """Temporal FLAG decoded at z = mu_H (or z = 0) on the frames `split` = full.take(indices)."""
    window = split_windows(full, indices, model.window)
    vis = full_visibility(len(split))

    def run(w: Window, obs: Tensor, betas: Tensor, v: Tensor) -> Tensor:
        return model.generate(obs, betas, v, mode=mode, temporal=model.encode_window(w))  # type: ignore[arg-type]

    return timed(lambda: _batched_windows(run, window, split.obs, split.betas, vis))


def predict_temporal_regressor(model: TemporalRegressor, full: Split, split: Split,
                               indices: np.ndarray) -> Prediction:
    window = split_windows(full, indices, model.cfg.window)
    return timed(lambda: _batched_windows(lambda w, o, b: model(o, b, w), window, split.obs, split.betas))

