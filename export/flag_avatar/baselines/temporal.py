"""The temporal baseline: the MLP regressor reading the same window as temporal FLAG.

    python -m flag_avatar.baselines temporal --data .cache/dataset --out export/weights/temporal-regressor.pt

Same causal encoder over the same windows (with the same headset simulation and augmentation), its
features appended to the per-frame regressor's input, the same pose loss, step budget and selection on
validation as the per-frame regressor.
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from flag_avatar import rotations as R
from flag_avatar.baselines.mlp import IN_DIM, inputs, rotation_mlp
from flag_avatar.baselines.train import Budget, _cosine, rotations_loss
from flag_avatar.body.kinematics import fk_of
from flag_avatar.body.load import load_body
from flag_avatar.body.skeleton import NUM_JOINTS
from flag_avatar.data.dataset import split_sha256
from flag_avatar.model.average import applied, weight_average
from flag_avatar.model.config import TemporalConfig, TrainConfig
from flag_avatar.model.temporal import TemporalEncoder, Window
from flag_avatar.paths import ROOT, display
from flag_avatar.train import Data, batch_window, head_aligned_errors_mm, make_augment

FORMAT = "flag-avatar/temporal-regressor-v1"


class TemporalRegressor(nn.Module):
    def __init__(self, cfg: TemporalConfig, hidden: int = 512, depth: int = 3) -> None:
        super().__init__()
        self.cfg = cfg
        self.encoder = TemporalEncoder(cfg)
        self.mlp = rotation_mlp(IN_DIM + cfg.features, hidden, depth)

    def set_input_stats(self, obs: Tensor, betas: Tensor, window: Window) -> None:
        self.encoder.fit_stats(window)
        x = inputs(obs, betas)
        # The encoder's features are learned; only the per-frame inputs are standardised.
        self.mlp.in_mean.zero_()
        self.mlp.in_std.fill_(1.0)
        self.mlp.in_mean[: x.shape[1]] = x.mean(0)
        self.mlp.in_std[: x.shape[1]] = x.std(0).clamp_min(1e-4)

    def rotations(self, obs: Tensor, betas: Tensor, window: Window) -> Tensor:
        """(B,22,3,3) local rotations."""
        x = torch.cat([inputs(obs, betas), self.encoder(window)], dim=-1)
        return R.rot6d_to_matrix(self.mlp(x).reshape(-1, NUM_JOINTS, 6))

    def forward(self, obs: Tensor, betas: Tensor, window: Window) -> Tensor:
        """(B,66) local axis-angle pose."""
        return R.matrix_to_axis_angle(self.rotations(obs, betas, window)).reshape(obs.shape[0], -1)


def train_temporal_regressor(data: Data, body: Any, budget: Budget, cfg: TemporalConfig,
                             augment: Any) -> tuple[TemporalRegressor, dict[str, Any]]:
    """AdamW with cosine decay over budget.max_steps; the validation step with the lowest head-aligned
    MPJPE is kept, as for the per-frame regressor."""
    torch.manual_seed(budget.seed)
    model = TemporalRegressor(cfg, budget.hidden, budget.depth)
    g = torch.Generator().manual_seed(budget.seed)
    stats = data.batch(8192, g)
    ones = torch.ones(stats["pose"].shape[0], 2)
    model.set_input_stats(stats["obs"], stats["betas"], batch_window(stats, ones, cfg, g))
    opt = torch.optim.AdamW(model.parameters(), lr=budget.lr, weight_decay=budget.weight_decay)
    average = weight_average(list(model.parameters()), budget.ema)
    fk = fk_of(body)
    v = data.val
    n_val = v["pose"].shape[0]
    val_window = batch_window(v, torch.ones(n_val, 2), cfg, torch.Generator().manual_seed(1), simulate=False)
    best: dict[str, Any] = {"mpjpe_mm": math.inf, "step": 0, "state": None}
    curve: list[tuple[int, float]] = []
    t0 = time.perf_counter()
    total = budget.max_steps
    losses: list[float] = []
    pairs = budget.w_speed > 0 or budget.w_foot_speed > 0
    pair_rate = cfg.rate if pairs else None
    for i in range(total):
        _cosine(opt, budget.lr, i, total)
        b = data.batch(budget.batch, g, pairs)
        if augment is not None:
            b = augment(b, g, pairs)
        n = b["pose"].shape[0]
        window = batch_window(b, torch.ones(n, 2), cfg, g)
        model.train()
        rot = model.rotations(b["obs"], b["betas"], window)
        loss = rotations_loss(rot, body, b["betas"], b["pose"], b["joints"], budget.w_wrist,
                              budget.w_joints, budget.w_speed, pair_rate, budget.w_foot_speed)
        opt.zero_grad()
        loss.backward()
        opt.step()
        if average is not None:
            average.update()
        losses.append(loss.item())
        if (i + 1) % budget.eval_every == 0 or i + 1 == total:
            model.eval()
            # Step selection checks and keeps the averaged weights.
            with applied(average), torch.no_grad():
                p = model(v["obs"], v["betas"], val_window)
                m = head_aligned_errors_mm(fk, v, p, torch.ones(n_val, 2))[0]
                if m < best["mpjpe_mm"]:
                    best.update(mpjpe_mm=m, step=i + 1, state=copy.deepcopy(model.state_dict()))
            curve.append((i + 1, m))
            print(f"temporal_regressor step {i + 1}/{total}: val {m:.2f} mm", file=sys.stderr)
    model.load_state_dict(best["state"])
    model.eval()
    info = {"steps": total, "selected_step": best["step"], "val_mpjpe_mm": round(best["mpjpe_mm"], 2),
            "val_curve": curve, "seconds": round(time.perf_counter() - t0, 1), "batch": budget.batch,
            "hidden": budget.hidden, "depth": budget.depth, "ema": budget.ema, "w_wrist": budget.w_wrist,
            "w_joints": budget.w_joints, "w_speed": budget.w_speed,
            "w_foot_speed": budget.w_foot_speed, "source_balance": budget.source_balance,
            "augment": augment is not None, "seed": budget.seed,
            "final_loss": float(sum(losses[-100:]) / max(1, len(losses[-100:])))}
    return model, info


def save(path: Path, model: TemporalRegressor, meta: dict[str, Any]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {"format": FORMAT, "meta": meta, "temporal": asdict(model.cfg), "mlp_config": model.mlp.config,
            "state": model.state_dict()}
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(blob, tmp)
    tmp.replace(path)
    return path


def load(path: Path) -> tuple[TemporalRegressor, dict[str, Any]]:
    if not path.is_file():
        raise FileNotFoundError(f"temporal regressor weights not found: {path}")
    blob = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ValueError(f"{path}: not a temporal regressor file (format {FORMAT!r} expected)")
    cfg = TemporalConfig(**blob["temporal"])
    model = TemporalRegressor(cfg, blob["mlp_config"]["hidden"], blob["mlp_config"]["depth"])
    model.load_state_dict(blob["state"])
    return model.eval(), dict(blob["meta"])


def add_parser(sub: Any) -> None:
    t = sub.add_parser("temporal", help="train the temporal regressor")
    t.add_argument("--data", type=Path, default=ROOT / ".cache" / "dataset")
    t.add_argument("--body", type=Path, default=ROOT / "public" / "models" / "body.bin")
    t.add_argument("--out", type=Path, default=ROOT / "export" / "weights" / "temporal-regressor.pt")
    t.add_argument("--window", type=int, default=30, help="frames per window (as temporal.window)")
    t.add_argument("--max-steps", type=int, default=4000, help="the per-frame regressor's budget")
    t.add_argument("--eval-every", type=int, default=500)
    t.add_argument("--val-frames", type=int, default=4096)
    t.add_argument("--source-balance", type=float, default=0.5)
    t.add_argument("--w-wrist", type=float, default=3.0)
    t.add_argument("--w-joints", type=float, default=1.0, help="joint weight of the pose loss (as FLAG's)")
    t.add_argument("--w-speed", type=float, default=0.0,
                   help="weight of the error speed between consecutive frames (as FLAG's train.w_speed)")
    t.add_argument("--w-foot-speed", type=float, default=0.0,
                   help="weight of the feet's error speed on the same pairs (as FLAG's train.w_foot_speed)")
    t.add_argument("--ema", type=float, default=0.0,
                   help="decay of the running average of the weights, validated and kept (FLAG's train.ema)")
    t.add_argument("--hidden", type=int, default=1024, help="as the shipped per-frame regressor")
    t.add_argument("--depth", type=int, default=3)
    t.add_argument("--batch", type=int, default=256)
    t.add_argument("--augment", choices=("on", "off"), default="on",
                   help="FLAG's mirroring / betas augmentation (needs the shipped body)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--threads", type=int, default=1)


def main(args: argparse.Namespace) -> int:
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    cfg = TemporalConfig(window=args.window)
    data = Data.load(args.data, args.val_frames, torch.device("cpu"), args.source_balance, args.window)
    body = load_body(args.body)
    budget = Budget(max_steps=args.max_steps, eval_every=args.eval_every, source_balance=args.source_balance,
                    w_wrist=args.w_wrist, w_joints=args.w_joints, w_speed=args.w_speed,
                    w_foot_speed=args.w_foot_speed, seed=args.seed,
                    ema=args.ema, hidden=args.hidden, depth=args.depth, batch=args.batch)
    augment = make_augment(body, TrainConfig()) if args.augment == "on" else None
    model, info = train_temporal_regressor(data, body, budget, cfg, augment)
    meta = {"data": display(args.data), "window": args.window, "regressor": info,
            "train_sha256": split_sha256(args.data / "train.npz")}
    print(save(args.out, model, meta))
    return 0
