"""Training and storing the learned baselines (the MLP regressor and the MLP latent regressor).

    python -m flag_avatar.baselines train --data .cache/dataset --checkpoint export/weights/flag.pt

Both train on the train split only, with a wall-clock budget per model (CPU-friendly); the file records
what they were trained on so the evaluation can refuse stale weights.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor
from tqdm import tqdm

from flag_avatar import rotations as R
from flag_avatar.baselines.mlp import LatentRegressor, Regressor, inputs
from flag_avatar.body.kinematics import Kinematics, fk, fk_of
from flag_avatar.data.split import Split
from flag_avatar.model.average import applied, weight_average
from flag_avatar.model.data import source_weights
from flag_avatar.model.losses import pose_loss, pose_terms
from flag_avatar.model.surface import FlagModel, batched, full_visibility
from flag_avatar.train import Augment, head_aligned_errors_mm

FORMAT = "flag-avatar/baselines-v1"


@dataclass
class Budget:
    minutes: float = 3.0
    max_steps: int = 20000
    batch: int = 256
    lr: float = 1e-3
    seed: int = 0
    hidden: int = 512
    depth: int = 3
    weight_decay: float = 0.0
    ema: float = 0.0  # as FLAG's train.ema: validated and kept weights are the running average
    w_wrist: float = 3.0  # as FLAG's pose loss
    w_joints: float = 1.0
    w_speed: float = 0.0  # temporal regressor only: as FLAG's train.w_speed
    w_foot_speed: float = 0.0  # temporal regressor only: as FLAG's train.w_foot_speed
    eval_every: int = 500  # validation for the regressor's step selection
    source_balance: float = 0.0  # as FLAG's train.source_balance: frame weight (frames of its source)^-x


@dataclass
class Baselines:
    regressor: Regressor | None
    latent: LatentRegressor | None
    meta: dict[str, Any] = field(default_factory=dict)


def _steps_for_budget(
    step: Callable[[int, int], float], budget: Budget, desc: str
) -> tuple[int, list[float]]:
    """Run `step(i, total)` (returns the loss); `total` is sized from a short probe so the run fits the
    time budget, and the caller's cosine schedule decays over it."""
    losses: list[float] = []
    probe = min(20, budget.max_steps)
    t0 = time.perf_counter()
    for i in range(probe):
        losses.append(step(i, budget.max_steps))
    per_step = (time.perf_counter() - t0) / max(probe, 1)
    total = int(min(budget.max_steps, max(probe, budget.minutes * 60.0 / max(per_step, 1e-6))))
    bar = tqdm(range(probe, total), desc=desc, initial=probe, total=total, mininterval=2.0)
    for i in bar:
        losses.append(step(i, total))
        if i % 100 == 0:
            bar.set_postfix(loss=f"{np.mean(losses[-100:]):.4f}")
    return total, losses


def _cosine(opt: torch.optim.Optimizer, base: float, i: int, total: int) -> None:
    for g in opt.param_groups:
        g["lr"] = base * 0.5 * (1 + math.cos(math.pi * min(i / max(total, 1), 1.0)))


def regressor_loss(
    model: Regressor, body: Kinematics, obs: Tensor, betas: Tensor, pose: Tensor, joints: Tensor,
    w_wrist: float = 3.0, w_joints: float = 1.0,
) -> Tensor:
    """The pose loss FLAG's decoded poses are trained with (`flag_avatar.model.losses.pose_terms`):
    local rotations + w_joints * root-relative joints + w_wrist * head-relative wrists (metres)."""
    return rotations_loss(model.rotations(obs, betas), body, betas, pose, joints, w_wrist, w_joints)


def rotations_loss(rot: Tensor, body: Kinematics, betas: Tensor, pose: Tensor, joints: Tensor,
                   w_wrist: float, w_joints: float = 1.0, w_speed: float = 0.0,
                   pair_rate: float | None = None, w_foot_speed: float = 0.0) -> Tensor:
    """`regressor_loss` of predicted local rotations (B,22,3,3), whichever model predicted them; with
    `pair_rate`, a batch of pairs of consecutive frames, plus w_speed * their `error_speed` and
    w_foot_speed * the feet's."""
    gt_rot = R.axis_angle_to_matrix(pose.reshape(-1, 22, 3))
    pred, _ = fk(body, betas, R.matrix_to_axis_angle(rot))
    terms = pose_terms(rot, pred, gt_rot, joints, pair_rate)
    return pose_loss(terms, w_wrist, w_joints, w_speed, w_foot_speed)


def _split_batch(split: Split, idx: Tensor) -> dict[str, Tensor]:
    return {"pose": split.pose[idx], "trans": split.trans[idx], "betas": split.betas[idx],
            "joints": split.joints[idx], "obs": split.obs[idx]}


def validation_mpjpe_mm(model: Regressor, body: Kinematics, val: Split) -> float:
    """Head-aligned MPJPE (mm) on `val`, the figure FLAG's training validates on."""
    with torch.no_grad():
        pred = model(val.obs, val.betas)
    v = {"obs": val.obs, "betas": val.betas, "joints": val.joints}
    return head_aligned_errors_mm(fk_of(body), v, pred, full_visibility(len(val)))[0]


def train_regressor(
    train: Split, body: Kinematics, budget: Budget, val: Split | None = None, augment: Augment | None = None
) -> tuple[Regressor, dict[str, Any]]:
    """Adam(W) with cosine decay over the budget; with `val`, the weights of the validation step with the
    lowest MPJPE are kept (step selection), and `augment` is FLAG's batch augmentation."""
    torch.manual_seed(budget.seed)
    model = Regressor(hidden=budget.hidden, depth=budget.depth)
    model.mlp.set_input_stats(inputs(train.obs, train.betas))
    opt = torch.optim.AdamW(model.parameters(), lr=budget.lr, weight_decay=budget.weight_decay)
    average = weight_average(list(model.parameters()), budget.ema)
    g = torch.Generator().manual_seed(budget.seed)
    n = len(train)
    best: dict[str, Any] = {"mpjpe_mm": math.inf, "step": 0, "state": None}
    curve: list[tuple[int, float]] = []
    t0 = time.perf_counter()

    weights = None
    if budget.source_balance > 0:
        weights = source_weights(torch.as_tensor(train.source), budget.source_balance)

    def step(i: int, total: int) -> float:
        if weights is None:
            idx = torch.randint(0, n, (budget.batch,), generator=g)
        else:
            idx = torch.multinomial(weights, budget.batch, replacement=True, generator=g)
        _cosine(opt, budget.lr, i, total)
        b = _split_batch(train, idx)
        if augment is not None:
            b = augment(b, g)
        model.train()
        loss = regressor_loss(model, body, b["obs"], b["betas"], b["pose"], b["joints"], budget.w_wrist,
                              budget.w_joints)
        opt.zero_grad()
        loss.backward()
        opt.step()
        if average is not None:
            average.update()
        if val is not None and ((i + 1) % budget.eval_every == 0 or i + 1 == total):
            model.eval()
            with applied(average):
                m = validation_mpjpe_mm(model, body, val)
                curve.append((i + 1, m))
                if m < best["mpjpe_mm"]:
                    best.update(mpjpe_mm=m, step=i + 1, state=copy.deepcopy(model.state_dict()))
        return loss.item()

    total, losses = _steps_for_budget(step, budget, "mlp_regressor")
    if best["state"] is not None:
        model.load_state_dict(best["state"])
    elif average is not None:
        average.copy_to_params()
    model.eval()
    info: dict[str, Any] = {
        "steps": total, "final_loss": float(np.mean(losses[-100:])), "batch": budget.batch,
        "seconds": round(time.perf_counter() - t0, 1), "augment": augment is not None,
        "hidden": budget.hidden, "depth": budget.depth, "weight_decay": budget.weight_decay,
        "ema": budget.ema, "source_balance": budget.source_balance, "w_wrist": budget.w_wrist,
        "w_joints": budget.w_joints, "seed": budget.seed,
    }
    if val is not None:
        info.update(selected_step=best["step"], val_mpjpe_mm=round(best["mpjpe_mm"], 2), val_curve=curve)
    return model, info


def oracle_latents(model: FlagModel, split: Split, idx: np.ndarray) -> Tensor:
    """z* = f(pose; c) for the given frames, with both hands visible."""
    t = torch.as_tensor(idx, dtype=torch.long)
    obs, betas, pose = split.obs[t], split.betas[t], split.pose[t].reshape(len(t), -1)
    vis = full_visibility(len(t))
    z, _ = batched(model.normalize, pose, obs, betas, vis, batch=4096)
    return z


def train_latent(
    train: Split, flow: FlagModel, budget: Budget, max_frames: int = 200_000
) -> tuple[LatentRegressor, dict[str, Any]]:
    rng = np.random.default_rng(budget.seed)
    idx = (
        np.arange(len(train))
        if len(train) <= max_frames
        else np.sort(rng.choice(len(train), max_frames, False))
    )
    z_star = oracle_latents(flow, train, idx)
    if not torch.isfinite(z_star).all():
        raise ValueError("the flow produced non-finite z* on training poses")
    t = torch.as_tensor(idx, dtype=torch.long)
    x = inputs(train.obs[t], train.betas[t])
    torch.manual_seed(budget.seed)
    model = LatentRegressor(hidden=budget.hidden, depth=budget.depth, latent_dim=z_star.shape[1])
    model.mlp.set_input_stats(x)
    opt = torch.optim.Adam(model.parameters(), lr=budget.lr)
    g = torch.Generator().manual_seed(budget.seed + 1)

    def step(i: int, total: int) -> float:
        b = torch.randint(0, len(idx), (budget.batch,), generator=g)
        _cosine(opt, budget.lr, i, total)
        loss = (model.mlp(x[b]) - z_star[b]).square().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        return loss.item()

    t0 = time.perf_counter()
    total, losses = _steps_for_budget(step, budget, "mlp_latent")
    model.eval()
    return model, {"steps": total, "final_mse": float(np.mean(losses[-100:])), "frames": int(len(idx)),
                   "seconds": round(time.perf_counter() - t0, 1)}


def save(path: str | Path, baselines: Baselines) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {
        "format": FORMAT,
        "meta": baselines.meta,
        "regressor": None if baselines.regressor is None else baselines.regressor.state_dict(),
        "regressor_config": None if baselines.regressor is None else baselines.regressor.mlp.config,
        "latent": None if baselines.latent is None else baselines.latent.state_dict(),
        "latent_config": None if baselines.latent is None else baselines.latent.mlp.config,
    }
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(blob, tmp)
    tmp.replace(path)
    return path


def load(path: str | Path) -> Baselines:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"baseline weights not found: {path}")
    blob = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ValueError(f"{path}: not a baselines file (format {FORMAT!r} expected)")
    regressor = latent = None
    if blob["regressor"] is not None:
        cfg = blob["regressor_config"]
        regressor = Regressor(hidden=cfg["hidden"], depth=cfg["depth"])
        regressor.load_state_dict(blob["regressor"])
        regressor.eval()
    if blob["latent"] is not None:
        cfg = blob["latent_config"]
        latent = LatentRegressor(hidden=cfg["hidden"], depth=cfg["depth"], latent_dim=cfg["out_dim"])
        latent.load_state_dict(blob["latent"])
        latent.eval()
    return Baselines(regressor, latent, dict(blob["meta"]))
