"""The library's post-process options as evaluation methods, each on whole runs of consecutive frames in
order (as a headset stream would see them): the latent fit warm-started from the previous frame
(flag_mu_fit_latent), arm IK on the flag_mu pose (flag_mu_ik), both (flag_mu_fit_latent_ik), and the
One Euro filter over flag_mu's local rotations (flag_mu_filtered). State restarts at every run start."""

from __future__ import annotations

import time

import numpy as np
import torch
from torch import Tensor

from flag_avatar import rotations as R
from flag_avatar.body.kinematics import Kinematics, fk
from flag_avatar.body.skeleton import HEAD
from flag_avatar.data.split import Split
from flag_avatar.evaluate.methods import Prediction, flag_latent_mu
from flag_avatar.hands.ik import reach_wrists
from flag_avatar.hands.latent_fit import RESIDUAL_ROWS, LatentFitConfig, fit_latent
from flag_avatar.hands.one_euro import OneEuroParams, one_euro_step
from flag_avatar.model.surface import FlagModel, full_visibility, visible_obs

FPS = 30.0  # the dataset's frame rate (metrics.jitter)


def runs(split: Split) -> list[np.ndarray]:
    """Index arrays of maximal runs of consecutive frames of one clip (the split is sorted by clip, frame)."""
    n = len(split)
    if n == 0:
        return []
    cut = (np.diff(split.clip_id) != 0) | (np.diff(split.frame) != 1)
    starts = np.r_[0, np.flatnonzero(cut) + 1]
    ends = np.r_[starts[1:], n]
    return [np.arange(s, e) for s, e in zip(starts, ends, strict=True)]


def _steps(split: Split) -> list[np.ndarray]:
    """Frame indices of step t of every run that is that long: runs advance together, in order."""
    rs = runs(split)
    longest = max((len(r) for r in rs), default=0)
    return [np.array([r[t] for r in rs if len(r) > t], dtype=np.int64) for t in range(longest)]


def _run_start(split: Split, idx: np.ndarray) -> Tensor:
    prev = idx - 1
    first = (idx == 0) | (split.clip_id[np.maximum(prev, 0)] != split.clip_id[idx])
    first |= split.frame[np.maximum(prev, 0)] != split.frame[idx] - 1
    return torch.as_tensor(first)


def fit_latent_stream(model: FlagModel, body: Kinematics, split: Split, cfg: LatentFitConfig,
                      vis: Tensor | None = None) -> Tensor:
    """(N,66) poses of the latent fit, each frame warm-started from its predecessor's z and damping;
    `vis` (N,2) the tracked hands (default both)."""
    n = len(split)
    vis = full_visibility(n) if vis is None else vis
    with torch.no_grad():
        mu, log_sigma = (t.double() for t in flag_latent_mu(model, split, vis))
        rest = body.rest_joints(split.betas).double()
    region = cfg.prior == "region"
    z = torch.zeros(n, mu.shape[1], dtype=torch.float64)
    damping = torch.full((n,), cfg.damping, dtype=torch.float64)
    pose = torch.zeros(n, mu.shape[1], dtype=torch.float64)
    # The carried Jacobian is state of a run, not of a frame: one per run (8 MB, not 0.5 GB for a split).
    run_of = np.empty(n, dtype=np.int64)
    for k, r in enumerate(runs(split)):
        run_of[r] = k
    jac = torch.zeros(int(run_of.max(initial=-1)) + 1, RESIDUAL_ROWS, mu.shape[1], dtype=torch.float64)
    age = torch.full((n,), -1, dtype=torch.long)
    for idx in _steps(split):
        first = _run_start(split, idx)
        prev = np.maximum(idx - 1, 0)
        z0 = torch.where(first[:, None], mu[idx], z[prev])
        d0 = torch.where(first, torch.full_like(damping[idx], cfg.damping), damping[prev])
        a0 = torch.where(first, torch.full_like(age[idx], -1), age[prev])
        obs, betas, v = visible_obs(split.obs[idx], vis[idx]), split.betas[idx], vis[idx]

        def decode(rows: Tensor, obs: Tensor = obs, betas: Tensor = betas, v: Tensor = v) -> Tensor:
            b, k, d = rows.shape
            rep = lambda t: t.repeat_interleave(k, 0)  # noqa: E731
            with torch.no_grad():
                return model.generate(rows.reshape(b * k, d), rep(obs), rep(betas), rep(v)).reshape(b, k, d)

        run = run_of[idx]
        res = fit_latent(decode, rest[idx], obs, v, z0, cfg, d0, jac[run], a0,
                         mu[idx] if region else None, log_sigma[idx].exp() if region else None)
        z[idx], damping[idx], pose[idx] = res.z, res.damping, res.pose
        jac[run], age[idx] = res.jacobian, res.jacobian_age
    return pose.float()


def ik_on(body: Kinematics, split: Split, pose: Tensor, vis: Tensor | None = None) -> Tensor:
    """Arm IK onto the observed wrists (head-aligned, as the library places the body under the head), the
    tracked ones (`vis` (N,2), default both)."""
    with torch.no_grad():
        joints, _ = fk(body, split.betas, pose)
        rest = body.rest_joints(split.betas)
    shift = split.obs[:, 0, 6:9] - joints[:, HEAD]
    goal_pos = split.obs[:, 1:, 6:9] - shift[:, None]
    goal_rot = R.rot6d_to_matrix(split.obs[:, 1:, :6])
    out, _ = reach_wrists(rest, pose, goal_pos, goal_rot, full_visibility(len(split)) if vis is None else vis)
    return out.float()


def _world_root(split: Split, pose: Tensor, to_world: bool) -> Tensor:
    if split.yaw is None:
        return pose
    yaw = split.yaw.double() * (1 if to_world else -1)
    ry = R.axis_angle_to_matrix(torch.stack([torch.zeros_like(yaw), yaw, torch.zeros_like(yaw)], -1))
    out = pose.clone()
    out[:, :3] = R.matrix_to_axis_angle(ry @ R.axis_angle_to_matrix(pose[:, :3]))
    return out


def filtered(split: Split, pose: Tensor, params: OneEuroParams | None = None) -> Tensor:
    """One Euro over each joint's local rotation quaternion (the root's in the world frame), per run."""
    n = len(split)
    world = _world_root(split, pose.double().reshape(n, 66), to_world=True)
    q = R.matrix_to_quaternion(R.axis_angle_to_matrix(world.reshape(n, 22, 3)))
    # Filter state per frame: a frame's output and speed are the state its successor starts from.
    out = torch.zeros_like(q)
    speed = torch.zeros_like(q)
    for idx in _steps(split):
        first = _run_start(split, idx)[:, None, None]
        prev = np.maximum(idx - 1, 0)
        last = out[prev]
        # q and -q are one rotation: follow the hemisphere of the filter's state.
        x = torch.where(((q[idx] * last).sum(-1, keepdim=True) < 0) & ~first, -q[idx], q[idx])
        value, sp = one_euro_step(last, speed[prev], x, 1.0 / FPS, params or OneEuroParams())
        out[idx] = torch.where(first, x, value)
        speed[idx] = torch.where(first, torch.zeros_like(sp), sp)
    out = out / out.norm(dim=-1, keepdim=True)
    local = R.matrix_to_axis_angle(R.quaternion_to_matrix(out)).reshape(n, 66)
    return _world_root(split, local, to_world=False).float()


def predict(model: FlagModel, body: Kinematics, split: Split, flag_mu: Tensor, cfg: LatentFitConfig) -> dict:
    """The four methods' Predictions; flag_mu is the flag_mu pose they post-process."""

    def timed(fn) -> tuple[Prediction, Tensor]:  # noqa: ANN001
        t0 = time.perf_counter()
        pose = fn()
        return Prediction(pose, None, time.perf_counter() - t0), pose

    fit_pred, fit_pose = timed(lambda: fit_latent_stream(model, body, split, cfg))
    ik_pred, _ = timed(lambda: ik_on(body, split, flag_mu))
    t0 = time.perf_counter()
    both = ik_on(body, split, fit_pose)
    both_pred = Prediction(both, None, fit_pred.seconds + time.perf_counter() - t0)
    filt_pred, _ = timed(lambda: filtered(split, flag_mu))
    return {
        "flag_mu_fit_latent": fit_pred,
        "flag_mu_ik": ik_pred,
        "flag_mu_fit_latent_ik": both_pred,
        "flag_mu_filtered": filt_pred,
    }
