"""Temporal methods on the evaluation frames: each frame's window comes from the whole split (the frames
before it in its clip, as a stream delivers them), so a selection of frames still sees its history."""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from flag_avatar.baselines.temporal import TemporalRegressor
from flag_avatar.data.split import Split
from flag_avatar.evaluate.methods import Prediction, timed
from flag_avatar.model.flag import FlagModel
from flag_avatar.model.surface import batched, full_visibility, visible_obs
from flag_avatar.model.temporal import Window, clip_starts, to_current_frame, window_rows


def split_windows(full: Split, indices: np.ndarray, window: int, visible: Tensor | None = None) -> Window:
    """Windows ending at `indices` of `full` (sorted by clip, frame); `visible` (N,2) which hands each frame
    of `full` tracks (default both)."""
    if full.yaw is None or full.origin is None:
        raise ValueError(f"{full.path}: a temporal model needs the split's 'yaw' and 'origin' fields")
    starts = clip_starts(torch.as_tensor(full.clip_id))
    rows, valid = window_rows(torch.as_tensor(indices, dtype=torch.long), starts, window)
    obs = to_current_frame(full.obs[rows], full.yaw[rows], full.origin[rows])
    if visible is None:
        return Window(obs, torch.ones(*rows.shape, 2), valid.to(obs.dtype))
    vis = visible[rows].to(obs.dtype)
    # A hidden hand's rows zeroed, as the model sees them at deployment.
    obs = visible_obs(obs.flatten(0, 1), vis.flatten(0, 1)).reshape(obs.shape)
    return Window(obs, vis, valid.to(obs.dtype))


def predict_flag_temporal(model: FlagModel, full: Split, split: Split, indices: np.ndarray,
                          mode: str = "mu", visible: Tensor | None = None) -> Prediction:
    """Temporal FLAG decoded at z = mu_H (or z = 0) on the frames `split` = full.take(indices); `visible`
    (N,2) of `full`'s frames, default every hand tracked."""
    w = split_windows(full, indices, model.window, visible)
    v = full_visibility(len(split)) if visible is None else visible[torch.as_tensor(indices)]

    def run(obs: Tensor, visible: Tensor, valid: Tensor, current: Tensor, betas: Tensor, v: Tensor) -> Tensor:
        temporal = model.encode_window(Window(obs, visible, valid))
        return model.generate(current, betas, v, mode=mode, temporal=temporal)  # type: ignore[arg-type]

    return timed(lambda: batched(run, w.obs, w.visible, w.valid, visible_obs(split.obs, v), split.betas, v))


def predict_temporal_regressor(model: TemporalRegressor, full: Split, split: Split,
                               indices: np.ndarray, visible: Tensor | None = None) -> Prediction:
    w = split_windows(full, indices, model.cfg.window, visible)
    v = full_visibility(len(split)) if visible is None else visible[torch.as_tensor(indices)]

    def run(obs: Tensor, visible: Tensor, valid: Tensor, current: Tensor, betas: Tensor) -> Tensor:
        return model(current, betas, Window(obs, visible, valid))

    return timed(lambda: batched(run, w.obs, w.visible, w.valid, visible_obs(split.obs, v), split.betas))

