"""The `Trainer`: runs the stages, checkpoints and resumes exactly, skips loss spikes, rolls back
divergences, logs and validates."""

from __future__ import annotations

import copy
import csv
import math
import time
from pathlib import Path
from typing import Any

import torch
from torch import Tensor
from tqdm import tqdm

from flag_avatar.body.kinematics import FK, head_aligned
from flag_avatar.body.skeleton import LEFT_WRIST, NUM_JOINTS, OBSERVED_JOINTS, POSE_DIM, RIGHT_WRIST
from flag_avatar.model import Config, FlagModel
from flag_avatar.model.average import WeightAverage, applied, weight_average
from flag_avatar.model.curriculum import sample_visible
from flag_avatar.model.data import joint_features
from flag_avatar.model.flag import Mode
from flag_avatar.model.flow import standard_normal_logprob
from flag_avatar.model.losses import (
    decoded_pose_terms,
    flow_nll,
    lra_losses,
    mjp_loss,
    pose_loss,
    rot6d_distance,
    rotation_distance,
    stationary_penalty,
)
from flag_avatar.model.temporal import Window

from .augmentation import Augment, hand_drop, per_pair
from .batches import Data, batch_window
from .log import CSV_HEADER, plot_log
from .schedule import CKPT_FORMAT, STAGES, TrainError, atomic_save, lr_at, stage_lr, stage_steps, step_seed

LOG_EVERY = 25
SPIKE_FACTOR = 3.0  # a step whose loss exceeds this many times the running mean is skipped
# Divergence: the short-term mean loss (about 10 steps) this far above the running mean (about 100), in
# units of max(|running mean|, 0.1). Single bad batches are skipped; a run that goes off anyway (seen at
# step 3,400 of a flow stage: the mode's rotation error 0.14 -> 3 within 300 steps) is taken back to the
# last checkpoint step where the two means agreed within CALM_MARGIN and goes on with other batches at
# half the learning rate, at most MAX_ROLLBACKS times a stage.
DIVERGE_MARGIN = 1.0
CALM_MARGIN = 0.25
MAX_ROLLBACKS = 3
# Training fields that only the stages after the flow read: a run started from another run's flow stage
# (--from-flow) may change these; a change to any other field would misstate how its flow was trained.
AFTER_FLOW_FIELDS = frozenset({
    "lra_steps", "vis_flow_steps", "vis_lra_steps", "lra_lr", "finetune_lr_scale", "curriculum_ramp",
    "hand_drop_p", "w_mjp", "w_rec", "w_lra_nll", "w_lra_mu", "w_lra_pose", "lra_latent_trains_mu",
})



class Trainer:
    def __init__(self, cfg: Config, data: Data, out: Path, seed: int, device: torch.device, fk: FK | None,
                 augment: Augment | None, quiet: bool = False) -> None:
        self.cfg, self.data, self.out, self.seed, self.device = cfg, data, out, seed, device
        self._observed = torch.tensor(OBSERVED_JOINTS, device=device)
        self.fk, self.augment, self.quiet = fk, augment, quiet
        # Frames per second of the batches' pairs of consecutive frames; None: no pairs.
        self.pair_rate = cfg.temporal.rate if cfg.train.w_speed > 0 else None
        torch.manual_seed(seed)
        self.model = FlagModel(cfg).to(device)
        self.done: list[str] = []
        self.stage: str | None = None
        self.step = 0
        self.opt: torch.optim.Optimizer | None = None
        self.opt_state: dict[str, Any] | None = None
        self.average: WeightAverage | None = None
        self.average_state: dict[str, Any] | None = None
        self.wall = 0.0
        self.log_path = out / "log.csv"
        # Running sums of the train metrics since the last log row (checkpointed: resume logs the same).
        self.acc: dict[str, float] = {}
        self.n_acc = 0
        # Running mean of the stage's accepted losses: a step far above it is not taken (see _train_step).
        self.loss_ema: float | None = None
        # Short-term mean of the loss, the last healthy state (in memory) and the rollbacks of this stage.
        self.loss_fast: float | None = None
        self.healthy: dict[str, Any] | None = None
        self.rollbacks = 0

    # checkpoints ------------------------------------------------------------------------------------
    def save(self) -> None:
        payload = {
            "format": CKPT_FORMAT,
            "config": self.cfg.to_dict(),
            "model": self.model.state_dict(),
            "optimizer": self.opt.state_dict() if self.opt is not None else None,
            "average": self.average.state_dict() if self.average is not None else None,
            "stage": self.stage,
            "step": self.step,
            "done": list(self.done),
            "seed": self.seed,
            "wall_s": self.wall,
            "acc": dict(self.acc),
            "n_acc": self.n_acc,
            "loss_ema": self.loss_ema,
            "loss_fast": self.loss_fast,
            "rollbacks": self.rollbacks,
        }
        atomic_save(payload, self.out / "checkpoint.pt")

    def resume(self) -> None:
        path = self.out / "checkpoint.pt"
        if not path.exists():
            raise TrainError(f"--resume: {path} does not exist")
        ck = torch.load(path, map_location=self.device, weights_only=False)
        if ck.get("format") != CKPT_FORMAT:
            raise TrainError(f"{path}: not a training checkpoint (format {ck.get('format')!r})")
        if ck["config"] != self.cfg.to_dict():
            raise TrainError(f"{path}: saved with config {ck['config']['name']!r}, different from --config")
        self.model.load_state_dict(ck["model"])
        self.done, self.stage, self.step = list(ck["done"]), ck["stage"], int(ck["step"])
        self.opt_state, self.wall = ck["optimizer"], float(ck.get("wall_s", 0.0))
        self.average_state = ck.get("average")
        self.acc, self.n_acc = dict(ck.get("acc", {})), int(ck.get("n_acc", 0))
        self.loss_ema = ck.get("loss_ema")
        self.loss_fast, self.rollbacks = ck.get("loss_fast"), int(ck.get("rollbacks", 0))
        self._truncate_log()

    def load_previous(self) -> None:
        """Starting a later stage in an OUT that already has the earlier ones (e.g. --stage lra)."""
        path = self.out / "checkpoint.pt"
        if path.exists():
            ck = torch.load(path, map_location=self.device, weights_only=False)
            if ck.get("stage") not in (None, *ck["done"]) and ck.get("step", 0) > 0:
                raise TrainError(f"{path}: stage {ck['stage']} is half done; pass --resume to continue it")
            self.model.load_state_dict(ck["model"])
            self.done = list(ck["done"])
            self.wall = float(ck.get("wall_s", 0.0))

    def adopt_flow(self, path: Path) -> None:
        """Start from another run's finished flow stage (its `flow.pt`): its flow, condition statistics and
        flow log rows; this run's seed and configuration then train the LRA from this run's own start."""
        if not path.exists():
            raise TrainError(f"--from-flow: {path} does not exist")
        try:
            src = torch.load(path, map_location=self.device, weights_only=False)
        except Exception as exc:  # a truncated or foreign file: say which, not an unpickling trace
            raise TrainError(f"--from-flow: {path} is not a training output ({exc})") from exc
        stages = list(src.get("training", {}).get("stage_steps", {})) if isinstance(src, dict) else []
        if stages != ["flow"]:
            raise TrainError(f"--from-flow: {path} is not a flow stage file (its training covers "
                             f"{', '.join(stages) or 'nothing'}); pass a run's flow.pt")
        theirs, ours = Config.from_dict(src["config"]).to_dict(), self.cfg.to_dict()
        differ = [f"{sec}.{k}" for sec in ("flow", "temporal", "train") for k in ours[sec]
                  if ours[sec][k] != theirs[sec][k] and not (sec == "train" and k in AFTER_FLOW_FIELDS)]
        if differ:
            raise TrainError(f"--from-flow: {path} was trained with other {', '.join(differ)}; only the "
                             "LRA and fine-tune settings may differ")
        state = self.model.state_dict()
        state.update({k: v for k, v in src["model"].items() if not k.startswith("lra.")})
        self.model.load_state_dict(state)
        self.done, self.stage, self.step = ["flow"], "flow", stage_steps(self.cfg, "flow")
        self.wall = float(src["training"]["seconds"])
        log = path.parent / "log.csv"
        if log.exists():
            with log.open() as f:
                self._write_rows([r for r in list(csv.reader(f))[1:] if r[1] == "flow"], mode="w")
        self.save()

    def _truncate_log(self) -> None:
        """Drop log rows written after the checkpoint, so a resumed run's log equals an uninterrupted one."""
        if not self.log_path.exists():
            return
        with self.log_path.open() as f:
            rows = list(csv.reader(f))[1:]
        order = {s: i for i, s in enumerate(STAGES)}
        cur = (order.get(self.stage or "", -1), self.step)
        keep = [r for r in rows if r[1] in self.done or (order[r[1]], int(r[2])) <= cur]
        self._write_rows(keep, mode="w")

    # logging ----------------------------------------------------------------------------------------
    def _write_rows(self, rows: list[list[Any]], mode: str = "a") -> None:
        new = mode == "w" or not self.log_path.exists()
        with self.log_path.open(mode, newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(CSV_HEADER)
            w.writerows(rows)

    def log(self, stage: str, step: int, split: str, metrics: dict[str, float]) -> None:
        wall = f"{self.wall:.1f}"
        self._write_rows([[wall, stage, step, split, k, f"{v:.6g}"] for k, v in metrics.items()])

    # stages -----------------------------------------------------------------------------------------
    def run(self, stages: tuple[str, ...], stop_after: int | None = None) -> bool:
        """Runs the stages not yet done; returns False when stopped early by `stop_after`."""
        budget = stop_after
        for stage in stages:
            if stage in self.done:
                continue
            missing = [s for s in STAGES[: STAGES.index(stage)] if s not in self.done]
            if missing:
                need = ", ".join(missing)
                raise TrainError(f"stage {stage}: needs {need} first in {self.out} (or --stage all)")
            if self.stage != stage:
                self.stage, self.step, self.opt_state, self.loss_ema = stage, 0, None, None
                self.average_state = None
                self.loss_fast, self.rollbacks = None, 0
            self.healthy = None
            finished, budget = self._run_stage(stage, budget)
            if not finished:
                return False
        return True

    def _params(self, stage: str) -> list[torch.nn.Parameter]:
        """The flow stages train the flow and the temporal encoder; the LRA reads the encoder frozen."""
        if stage not in ("flow", "vis_flow"):
            return list(self.model.lra.parameters())
        extra = list(self.model.temporal.parameters()) if self.model.temporal is not None else []
        return list(self.model.flow.parameters()) + extra

    def _run_stage(self, stage: str, budget: int | None) -> tuple[bool, int | None]:
        cfg, total = self.cfg, stage_steps(self.cfg, stage)
        if stage == "flow" and self.step == 0:
            self._fit_stats()
        flow_stage = stage in ("flow", "vis_flow")
        for p in self._params("flow"):
            p.requires_grad_(flow_stage)
        params = self._params(stage)
        self.opt = torch.optim.AdamW(params, lr=stage_lr(cfg, stage), weight_decay=cfg.train.weight_decay)
        if self.opt_state is not None:
            self.opt.load_state_dict(self.opt_state)
            self.opt_state = None
        self.average = weight_average(params, cfg.train.ema)
        if self.average is not None and self.average_state is not None:
            self.average.load_state_dict(self.average_state)
        self.average_state = None
        bar = tqdm(total=total, initial=self.step, desc=stage, disable=self.quiet, dynamic_ncols=True)
        t_last = time.perf_counter()
        while self.step < total:
            if budget is not None and budget <= 0:
                self.save()
                bar.close()
                return False, budget
            lr = lr_at(self.step, total, stage_lr(cfg, stage), cfg.train.warmup) * 0.5**self.rollbacks
            for group in self.opt.param_groups:
                group["lr"] = lr
            metrics = self._train_step(stage, self.step, total)
            for k, v in metrics.items():
                self.acc[k] = self.acc.get(k, 0.0) + v
            self.n_acc += 1
            self.step += 1
            now = time.perf_counter()
            self.wall += now - t_last
            t_last = now
            bar.update(1)
            bar.set_postfix(loss=f"{metrics['loss']:.4f}")
            if self._diverging():
                self._roll_back(stage, bar)
                continue
            if budget is not None:
                budget -= 1
            if self.step % LOG_EVERY == 0 or self.step == total:
                means = {k: v / self.n_acc for k, v in self.acc.items()}
                self.log(stage, self.step, "train", {**means, "lr": lr})
                self.acc, self.n_acc = {}, 0
            if self.step % cfg.train.eval_every == 0 or self.step == total:
                with applied(self.average):
                    val = self.evaluate(stage)
                val["epoch"] = self.step * cfg.train.batch / self.data.train["pose"].shape[0]
                self.log(stage, self.step, "val", val)
                shown = " ".join(f"{k}={v:.4g}" for k, v in val.items())
                bar.write(f"[{stage} {self.step}/{total}] {shown}")
                plot_log(self.log_path, self.out / "loss.png")
            if self.step % cfg.train.ckpt_every == 0 and self.step < total:
                self._keep_healthy()
                self.save()
        bar.close()
        if self.average is not None:
            self.average.copy_to_params()
            self.average = None
        self.done.append(stage)
        self.opt = None
        self.save()
        atomic_save(self.payload(), self.out / f"{stage}.pt")
        return True, budget

    def _above(self, margin: float) -> bool:
        if self.loss_fast is None or self.loss_ema is None:
            return False
        return self.loss_fast > self.loss_ema + margin * max(abs(self.loss_ema), 0.1)

    def _diverging(self) -> bool:
        return self.healthy is not None and self._above(DIVERGE_MARGIN)

    def _keep_healthy(self) -> None:
        assert self.opt is not None
        if self._above(CALM_MARGIN):
            return
        self.healthy = copy.deepcopy({
            "model": self.model.state_dict(), "optimizer": self.opt.state_dict(), "step": self.step,
            "average": self.average.state_dict() if self.average is not None else None,
            "loss_ema": self.loss_ema, "loss_fast": self.loss_fast, "acc": self.acc, "n_acc": self.n_acc,
        })

    def _roll_back(self, stage: str, bar: tqdm) -> None:
        assert self.healthy is not None and self.opt is not None
        if self.rollbacks >= MAX_ROLLBACKS:
            raise TrainError(f"stage {stage}: the loss diverged again at step {self.step} after "
                             f"{self.rollbacks} rollbacks (short-term mean {self.loss_fast:.4g}); lower the "
                             "learning rate")
        h = copy.deepcopy(self.healthy)
        diverged_at = self.step
        self.model.load_state_dict(h["model"])
        self.opt.load_state_dict(h["optimizer"])
        if self.average is not None:
            self.average.load_state_dict(h["average"])
        self.step, self.loss_ema, self.loss_fast = h["step"], h["loss_ema"], h["loss_fast"]
        self.acc, self.n_acc = h["acc"], h["n_acc"]
        self.rollbacks += 1
        self._truncate_log()
        self.log(stage, self.step, "train", {"rollback": float(self.rollbacks)})
        bar.write(f"[{stage}] the loss diverged at step {diverged_at}: back to step {self.step}, "
                  f"learning rate x{0.5**self.rollbacks:g}, other batches")
        bar.reset(total=bar.total)
        bar.update(self.step)

    def payload(self) -> dict[str, Any]:
        """Weights + config, and what training they took (steps per stage, wall-clock seconds)."""
        steps = {s: stage_steps(self.cfg, s) for s in self.done}
        training = {"stage_steps": steps, "steps": sum(steps.values()), "seconds": round(self.wall, 1)}
        return {**self.model.checkpoint_payload(), "training": training}

    @torch.no_grad()
    def _fit_stats(self, frames: int = 50_000) -> None:
        """Normalisation statistics of what training will see: a sample of the training set, augmented
        like the batches (mirroring makes the wrists symmetric, resampled betas widen the betas)."""
        g = torch.Generator().manual_seed(step_seed(self.seed, "flow", -1))
        n = self.data.train["pose"].shape[0]
        if self.model.temporal is not None:
            frames = min(frames, 8192)  # every sample carries a window of frames (and re-poses them)
        sample = self.data.batch(min(n, frames), g)
        if self.augment is not None:
            sample = self.augment(sample, g)
        window = None
        if self.model.temporal is not None:
            ones = torch.ones(sample["pose"].shape[0], 2, device=self.device)
            window = batch_window(sample, ones, self.cfg.temporal, g)
        self.model.fit_stats(sample["pose"].reshape(-1, POSE_DIM), sample["obs"], sample["betas"],
                             joint_features(sample), window)

    def _train_step(self, stage: str, step: int, total: int) -> dict[str, float]:
        # After a rollback the stage goes on with other batches than those it diverged on.
        seed = step_seed(self.seed, stage, step + 1_000_000 * self.rollbacks)
        torch.manual_seed(seed)  # Gumbel noise: reproducible per step, so resume is exact
        g = torch.Generator().manual_seed(seed)
        tc = self.cfg.train
        pairs = self.pair_rate is not None
        batch = self.data.batch(tc.batch, g, pairs)
        if self.augment is not None:
            batch = self.augment(batch, g, pairs)
        b = batch["pose"].shape[0]
        drop_p = tc.hand_drop_main_p if stage in ("flow", "lra") else tc.hand_drop_p
        vis = per_pair(hand_drop(b, drop_p, g) if drop_p > 0 else torch.ones(b, 2), pairs).to(self.device)
        pose = batch["pose"].reshape(b, POSE_DIM)
        window = batch_window(batch, vis, self.cfg.temporal, g) if self.model.temporal is not None else None
        assert self.opt is not None
        if stage in ("flow", "vis_flow"):
            self.model.train()
            parts, loss = self._flow_losses(batch, pose, vis, g, window)
        else:
            self.model.eval()
            self.model.lra.train()
            progress = step / max(1, total) if stage == "lra" else 1.0
            self.model.lra.tau = self.cfg.lra.tau_start + (self.cfg.lra.tau_end - self.cfg.lra.tau_start) * (
                progress if stage == "lra" else 1.0
            )
            parts, loss = self._lra_losses(batch, pose, vis, progress, g, window)
        self.opt.zero_grad(set_to_none=True)
        value = float(loss.detach())
        # A batch whose loss is not finite, or many times the running mean, would throw the flow off
        # (clipping bounds the step, not the damage): skip it. Long runs at full learning rate hit such
        # spikes now and then.
        spike = self.loss_ema is not None and value > SPIKE_FACTOR * self.loss_ema
        if self.loss_ema is not None:
            # A skipped batch counts at the spike threshold in the short-term mean: one spike stays one,
            # a run of them is a divergence (_diverging).
            cap = SPIKE_FACTOR * self.loss_ema
            capped = min(value, cap) if math.isfinite(value) else cap
            self.loss_fast = capped if self.loss_fast is None else 0.9 * self.loss_fast + 0.1 * capped
        if math.isfinite(value):
            # Skipped steps move the mean too: a lasting change of level is accepted after a few steps.
            self.loss_ema = value if self.loss_ema is None else 0.99 * self.loss_ema + 0.01 * value
        if not math.isfinite(value) or spike:
            return {k: float(v.detach()) for k, v in parts.items()} | {"loss": value, "skipped": 1.0}
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self._params(stage), tc.grad_clip)
        self.opt.step()
        if self.average is not None:
            self.average.update()
        return {k: float(v.detach()) for k, v in parts.items()} | {"loss": value, "skipped": 0.0}

    def _fk_betas(self, batch: dict[str, Tensor]) -> Tensor:
        """The body the pose losses put the decoded pose on: the true one, or with `aug_device_fk` the
        condition's (a calibrated guess on the augmented rows), against the true joints either way."""
        return batch.get("cond_betas", batch["betas"]) if self.cfg.train.aug_device_fk else batch["betas"]

    def _temporal(self, window: Window | None) -> Tensor | None:
        return self.model.encode_window(window) if window is not None else None

    def _flow_losses(self, batch: dict[str, Tensor], pose: Tensor, vis: Tensor, g: torch.Generator,
                     window: Window | None = None) -> tuple[dict[str, Tensor], Tensor]:
        tc = self.cfg.train
        # The condition's body may be a calibrated guess (device augmentation); the targets are the true one.
        cond_betas = batch.get("cond_betas", batch["betas"])
        ctx = self.model.context(batch["obs"], cond_betas, vis, self._temporal(window))
        # Dequantisation: the density is fit to poses blurred by the data's resolution, so dimensions
        # the retargeting leaves nearly constant cannot become needle-sharp.
        noisy = pose + tc.pose_noise * torch.randn(pose.shape, generator=g).to(pose.device)
        parts = flow_nll(self.model.flow, noisy, ctx)
        loss = tc.w_nll * parts.pop("loss")
        if tc.w_mode > 0 and self.fk is not None:
            mode = self.model.flow.inverse(ctx.new_zeros(ctx.shape[0], POSE_DIM), ctx)[0]
            terms = decoded_pose_terms(self.fk, self._fk_betas(batch), mode, pose, batch["joints"],
                                       self.pair_rate)
            parts.update({f"mode_{k}": v for k, v in terms.items()})
            loss = loss + tc.w_mode * pose_loss(terms, tc.w_wrist, tc.w_joints, tc.w_speed, tc.w_foot_speed)
            if tc.w_stationary > 0:
                parts["stationary"] = stationary_penalty(self.model.flow, mode.detach(), ctx,
                                                         tc.stationary_batch)
                loss = loss + tc.w_stationary * parts["stationary"]
        return parts, loss

    def _lra_losses(self, batch: dict[str, Tensor], pose: Tensor, vis: Tensor, progress: float,
                    g: torch.Generator | None,
                    window: Window | None = None) -> tuple[dict[str, Tensor], Tensor]:
        tc = self.cfg.train
        # The tracked joints' tokens are the observation (the same rows, unless device augmentation moved it).
        feats = joint_features(batch).index_copy(1, self._observed, batch["obs"])
        visible = per_pair(sample_visible(progress, tc.curriculum_ramp, vis.cpu(), g),
                           self.pair_rate is not None).to(self.device)
        with torch.no_grad():
            temporal = self._temporal(window)
        cond_betas = batch.get("cond_betas", batch["betas"])
        out = self.model.lra_forward(feats, visible, cond_betas, vis, temporal)
        ctx = self.model.context(batch["obs"], cond_betas, vis, temporal)
        with torch.no_grad():
            z_star = self.model.flow(pose, ctx)[0]
        parts = {
            "mjp": mjp_loss(out.joint_pred, self.model.joint_norm(feats), visible),
            "rec": rot6d_distance(out.pose6d, pose),
            # Dataset contract: joints = FK(betas, pose) + trans, so the true joints need no FK here.
            **lra_losses(self.model.flow, ctx, out.mu, out.log_sigma, pose, z_star, self._fk_betas(batch),
                         self.fk, target_joints=batch["joints"] - batch["trans"].unsqueeze(1),
                         latent_trains_mu=tc.lra_latent_trains_mu, pair_rate=self.pair_rate),
        }
        loss = (tc.w_mjp * parts["mjp"] + tc.w_rec * parts["rec"] + tc.w_lra_nll * parts["lra_nll"]
                + tc.w_lra_mu * parts["lra_mu"])
        if "lra_joints" in parts:
            decoded = {"rot": parts["lra_pose"], "joints": parts["lra_joints"], "wrist": parts["lra_wrist"]}
            if "lra_speed" in parts:
                decoded["speed"], decoded["foot_speed"] = parts["lra_speed"], parts["lra_foot_speed"]
            loss = loss + tc.w_lra_pose * pose_loss(decoded, tc.w_wrist, tc.w_joints, tc.w_speed,
                                                    tc.w_foot_speed)
        else:
            loss = loss + tc.w_lra_pose * parts["lra_pose"]
        return parts, loss

    # validation -------------------------------------------------------------------------------------
    @torch.no_grad()
    def evaluate(self, stage: str) -> dict[str, float]:
        self.model.eval()
        v = self.data.val
        n = v["pose"].shape[0]
        pose = v["pose"].reshape(n, POSE_DIM)
        ones = torch.ones(n, 2, device=self.device)
        g = torch.Generator().manual_seed(self.seed)
        tc = self.cfg.train
        drop_p = tc.hand_drop_p if stage.startswith("vis_") else tc.hand_drop_main_p
        drop = hand_drop(n, drop_p, g).to(self.device)
        out: dict[str, float] = {}
        settings = [("", ones)] + ([("_drop", drop)] if drop_p > 0 else [])
        for suffix, vis in settings:
            temporal = None
            if self.model.temporal is not None:
                gw = torch.Generator().manual_seed(self.seed + 1)
                win = batch_window(v, vis, self.cfg.temporal, gw, simulate=False)
                temporal = self.model.encode_window(win)
            ctx = self.model.context(v["obs"], v["betas"], vis, temporal)
            z_star, ld = self.model.flow(pose, ctx)
            out["nll" + suffix] = -float((standard_normal_logprob(z_star) + ld).mean()) / POSE_DIM
            out["z_norm" + suffix] = float(z_star.norm(dim=-1).mean())
            modes: tuple[Mode, ...] = ("zero",)
            if stage not in ("flow", "vis_flow"):
                modes = ("mu", "zero")
                mu, log_sigma = self.model.latent_region(v["obs"], v["betas"], vis, temporal)
                terms = lra_losses(self.model.flow, ctx, mu, log_sigma, pose, z_star, v["betas"], self.fk)
                out.update({k + suffix: float(t) for k, t in terms.items()})
                out["sigma" + suffix] = float(log_sigma.exp().mean())
            for mode in modes:
                pred = self.model.generate(v["obs"], v["betas"], vis, mode=mode, temporal=temporal)
                out[f"rot_{mode}{suffix}"] = float(rotation_distance(pred, pose))
                if self.fk is not None:
                    mpjpe, hand = head_aligned_errors_mm(self.fk, v, pred, vis)
                    out[f"mpjpe_{mode}_mm{suffix}"] = mpjpe
                    out[f"hand_{mode}_mm{suffix}"] = hand
        return out


def head_aligned_errors_mm(fk: FK, v: dict[str, Tensor], pred: Tensor, vis: Tensor) -> tuple[float, float]:
    """Mean joint error and mean tracked-wrist error (mm), the predicted body translated so its head sits
    on the observed head."""
    j, _ = fk(v["betas"], pred.reshape(-1, NUM_JOINTS, 3))
    err = (head_aligned(j, v["obs"]) - v["joints"]).norm(dim=-1)
    tracked = vis > 0.5
    hand = err[:, [LEFT_WRIST, RIGHT_WRIST]][tracked].mean() if bool(tracked.any()) else err.new_zeros(())
    return float(err.mean() * 1000.0), float(hand * 1000.0)


