"""`python -m flag_avatar.evaluate.select`: candidate weights side by side on the validation split, the
figures training configurations and baselines are chosen by (root-relative cm, like docs/results.md).

python -m flag_avatar.evaluate.select --flag RUN/model.pt OTHER/model.pt
    --regressor export/weights/baselines.pt
python -m flag_avatar.evaluate.select --flag export/weights/flag.pt --fit default prior=region,iterations=3

`--fit` adds, for each per-frame FLAG, the library's latent fit (flag_mu_fit_latent) with the given
LatentFitConfig fields, streamed over each window's frames in order as the evaluation streams them.
`--pose-fit N` adds, for each per-frame FLAG, the pose-space fit of the paper's Eq. 9 (the evaluation's
`optimise.fit` with FitConfig defaults, from the decoded mu_H) on N of the frames: its full-body MPJPE
at the start, at its lowest iterate and at the end.
`--device SCENARIO ...` adds, for each temporal FLAG and temporal regressor, rows on the evaluation's
device-realistic input (flag_avatar.evaluate.device's scenarios by name, drawn with the seeds the
evaluation draws them with): what augmentation recipes for real headsets are chosen by.

The last column is each row's full-body MPJPE minus the first row's on the same frames, with a 95 %
clip-bootstrap interval (flag_avatar.evaluate.paired): an interval that spans zero is a gap these clips
do not resolve.

Frames are picked as the evaluation picks them (windows of consecutive frames, seed 0), from the
validation split unless --split says otherwise, so the test split stays unseen until the choice is made.
"""

from __future__ import annotations

import argparse
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import torch

from flag_avatar.baselines import temporal as temporal_store
from flag_avatar.baselines import train as baseline_store
from flag_avatar.baselines.temporal import TemporalRegressor
from flag_avatar.body.load import load_body
from flag_avatar.body.model import BodyModel
from flag_avatar.data.split import Split, open_split
from flag_avatar.device.generator import SetCalibration, device_split
from flag_avatar.device.xr import HEIGHT_SIGMA, STANDING_EYE_RISE
from flag_avatar.evaluate import device, hands, methods, paired, temporal
from flag_avatar.evaluate.data import select_frames
from flag_avatar.evaluate.metrics import jitter
from flag_avatar.evaluate.optimise import FitConfig
from flag_avatar.evaluate.optimise import fit as pose_space_fit
from flag_avatar.hands.latent_fit import LatentFitConfig
from flag_avatar.model.config import override_value
from flag_avatar.model.flag import FlagModel
from flag_avatar.model.losses import logdet_gradient
from flag_avatar.model.surface import full_visibility, load_flag
from flag_avatar.paths import ROOT, display

COLUMNS = ("mpjpe_full_cm", "mpjpe_upper_cm", "mpjpe_lower_cm", "hand_error_cm", "jitter")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m flag_avatar.evaluate.select", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--flag", type=Path, nargs="*", default=[], help="FLAG weights: z = mu_H and z = 0")
    p.add_argument("--regressor", type=Path, nargs="*", default=[], help="baseline files with a regressor")
    p.add_argument("--temporal-regressor", type=Path, nargs="*", default=[],
                   help="temporal regressor files (python -m flag_avatar.baselines temporal)")
    p.add_argument("--fit", nargs="*", default=[], metavar="FIELD=VALUE,...",
                   help="latent fit settings to try ('default': LatentFitConfig as shipped)")
    p.add_argument("--pose-fit", type=int, default=0, metavar="FRAMES",
                   help="also run the pose-space fit (Eq. 9) on this many of the frames (0: off)")
    p.add_argument("--device", nargs="*", default=[], metavar="SCENARIO",
                   help="also score the temporal candidates on these device scenarios "
                        f"({', '.join(s.name for s in device.SCENARIOS)})")
    p.add_argument("--standing-eye-rise", type=float, default=STANDING_EYE_RISE, metavar="M",
                   help="with --device: the height calibration's (device/xr.py STANDING_EYE_RISES)")
    p.add_argument("--height-sigma", type=float, default=HEIGHT_SIGMA, metavar="M",
                   help="with --device: the arm span calibration's (device/xr.py HEIGHT_SIGMAS)")
    p.add_argument("--data", type=Path, default=ROOT / ".cache" / "dataset")
    p.add_argument("--split", default="val")
    p.add_argument("--body", type=Path, default=ROOT / "public" / "models" / "body.bin")
    p.add_argument("--max-frames", type=int, default=40000)
    p.add_argument("--window", type=int, default=64)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    return p


def fit_config(spec: str) -> LatentFitConfig:
    """'default' or 'field=value,...' (values as for `--set` of training, bare words for string fields)."""
    cfg = LatentFitConfig()
    if spec == "default":
        return cfg
    known = {f.name for f in fields(LatentFitConfig)}
    changes: dict[str, object] = {}
    for item in spec.split(","):
        key, sep, raw = item.partition("=")
        if not sep or key not in known:
            raise SystemExit(f"error: --fit {spec!r}: expected field=value with a field of LatentFitConfig "
                             f"({', '.join(sorted(known))})")
        try:
            changes[key] = override_value(f"--fit {spec!r}", key, raw, getattr(cfg, key))
        except ValueError as exc:
            raise SystemExit(f"error: {exc}") from exc
    return replace(cfg, **changes)


def mode_steepness(model: FlagModel, obs: torch.Tensor, betas: torch.Tensor) -> float:
    """Mean norm of the pose log-density's gradient at the decoded mode x = f(0; c), nats per radian: there
    the base density's gradient vanishes, so it is the log-determinant's, which a pose-space fit follows."""
    ctx = model.context(obs, betas, full_visibility(len(obs)))
    with torch.no_grad():
        mode = model.flow.inverse(ctx.new_zeros(len(obs), model.flow.dim), ctx)[0]
    return float(logdet_gradient(model.flow, mode, ctx.detach()).norm(dim=-1).mean())


def scenarios(names: list[str]) -> list[tuple[int, device.Scenario]]:
    """The named device scenarios with their place in device.SCENARIOS (the evaluation's seed offset)."""
    known = {s.name: (k, s) for k, s in enumerate(device.SCENARIOS)}
    for name in names:
        if name not in known:
            raise SystemExit(f"error: --device {name!r}: expected one of {', '.join(known)}")
    return [known[name] for name in names]


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    fits = [(spec, fit_config(spec)) for spec in args.fit]
    devices = scenarios(args.device)
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    full = open_split(args.data, args.split)
    selection = select_frames(full, args.max_frames, args.window, args.seed)
    split = full.take(selection.indices)
    body = load_body(args.body)
    if devices and not isinstance(body, BodyModel):
        raise SystemExit(f"error: --device needs a body with a mesh (the viewer sits at its eyes); "
                         f"{display(args.body)} has none")
    gt_jitter = jitter(split.to_world(split.joints), split.clip_id, split.frame)
    print(f"{args.split}: {len(split)} frames ({selection.note}); "
          f"ground-truth jitter {gt_jitter:.3f} m/s^2\n")
    print("| weights | decoding | " + " | ".join(c.removesuffix("_cm") for c in COLUMNS)
          + " | full vs first row, 95 % over clips |")
    print("| --- | --- |" + " ---: |" * (len(COLUMNS) + 1))
    first: list[np.ndarray] = []

    def row(name: str, how: str, pred: methods.Prediction, on: Split | None = None,
            vis: torch.Tensor | None = None) -> None:
        assert pred.pose is not None
        scores, frames = methods.score_with_frames(body, split if on is None else on, pred.pose, vis)
        # Gaps between candidates are often smaller than the spread over clips: say which are.
        full = frames["mpjpe_full_cm"]
        if first:
            c = paired.compare(full, first[0], split.clip_id, seed=args.seed)
            versus = f"{c['difference']:+.3f} [{c['interval'][0]:+.3f}, {c['interval'][1]:+.3f}]"
        else:
            first.append(full)
            versus = "—"
        print(f"| {name} | {how} | " + " | ".join(f"{scores[c]:.3f}" for c in COLUMNS) + f" | {versus} |",
              flush=True)

    for path in args.regressor:
        b = baseline_store.load(path)
        if b.regressor is None:
            raise SystemExit(f"error: {display(path)} holds no regressor")
        row(display(path), "regressor", methods.predict_regressor(b.regressor, split))
    regressors: list[tuple[Path, TemporalRegressor]] = []
    for path in args.temporal_regressor:
        reg, _ = temporal_store.load(path)
        regressors.append((path, reg))
        row(display(path), "temporal regressor", temporal.predict_temporal_regressor(reg, full, split,
                                                                                      selection.indices))
    fit_frames = split.take(torch.randperm(len(split), generator=torch.Generator().manual_seed(args.seed))
                            [: args.pose_fit].sort().values.numpy()) if args.pose_fit > 0 else None
    curves: list[str] = []
    temporal_flags: list[tuple[Path, FlagModel]] = []
    for path in args.flag:
        model = load_flag(path)
        inner = getattr(model, "model", None)
        if isinstance(inner, FlagModel) and inner.temporal is not None:
            temporal_flags.append((path, inner))
            for mode, how in (("mu", "z = mu_H"), ("zero", "z = 0")):
                row(display(path), how, temporal.predict_flag_temporal(inner, full, split,
                                                                       selection.indices, mode))
            continue
        row(display(path), "z = mu_H", methods.predict_flag_mu(model, split))
        row(display(path), "z = 0", methods.predict_flag_zero(model, split))
        for spec, cfg in fits:
            pose = hands.fit_latent_stream(model, body, split, cfg)
            row(display(path), f"fit {spec}", methods.Prediction(pose, None, 0.0))
        if fit_frames is not None:
            with torch.no_grad():
                mu, _ = model.lra(fit_frames.obs, fit_frames.betas, full_visibility(len(fit_frames)))
            curve = pose_space_fit(model, body, fit_frames, "pose", mu, FitConfig())["mpjpe_full_cm"]
            low = min(range(len(curve)), key=curve.__getitem__)
            steep = ""
            if isinstance(inner, FlagModel):
                grad = mode_steepness(inner, fit_frames.obs, fit_frames.betas)
                steep = f", |grad log|det J|| at z = 0 {grad:.2f}"
            curves.append(f"{display(path)}: start {curve[0]:.3f}, lowest {curve[low]:.3f} at iteration "
                          f"{low}, end {curve[-1]:.3f} after {len(curve) - 1}{steep}")
    calibration = SetCalibration(args.standing_eye_rise, args.height_sigma)
    for k, sc in devices:
        dev = device_split(full, body, calibration.on(sc), args.seed + k)
        on, vis = dev.split.take(selection.indices), dev.visible[torch.as_tensor(selection.indices)]
        for path, reg in regressors:
            row(display(path), f"temporal regressor, {sc.name}", temporal.predict_temporal_regressor(
                reg, dev.split, on, selection.indices, visible=dev.visible), on, vis)
        for path, inner in temporal_flags:
            row(display(path), f"z = mu_H, {sc.name}", temporal.predict_flag_temporal(
                inner, dev.split, on, selection.indices, visible=dev.visible), on, vis)
    if curves:
        print(f"\npose-space fit (Eq. 9) from z = mu_H, {len(fit_frames)} frames, full-body MPJPE cm:")
        print("\n".join(curves))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
