"""`python -m flag_avatar.evaluate`: every method and analysis on one split, into docs/results.{md,json}.

python -m flag_avatar.evaluate --checkpoint export/weights/flag.pt --data .cache/dataset --split test
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from flag_avatar.baselines import temporal as temporal_store
from flag_avatar.baselines import train as baseline_store
from flag_avatar.baselines.nearest import NearestNeighbour
from flag_avatar.body.kinematics import Kinematics, root_relative
from flag_avatar.body.load import load_body
from flag_avatar.body.model import BodyModel
from flag_avatar.data.dataset import split_sha256
from flag_avatar.data.split import Split, open_split
from flag_avatar.device.generator import SetCalibration
from flag_avatar.device.xr import HEIGHT_SIGMA, STANDING_EYE_RISE
from flag_avatar.evaluate import analyses, device, hands, methods, paired, planted, plots, report, temporal
from flag_avatar.evaluate.data import select_frames
from flag_avatar.evaluate.methods import METHOD_ORDER, Prediction
from flag_avatar.evaluate.metrics import floor_metrics, foot_skating, jitter, mpjpe
from flag_avatar.evaluate.optimise import FitConfig, optimisation_analysis
from flag_avatar.feet.contacts import load_contacts
from flag_avatar.hands.latent_fit import LatentFitConfig
from flag_avatar.model.flag import FlagModel as TemporalFlag
from flag_avatar.model.surface import FlagModel, ablation_method, load_flag, training_record
from flag_avatar.paths import ROOT, display, sha256_file


def git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
        )
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m flag_avatar.evaluate",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--checkpoint", type=Path, default=ROOT / "export" / "weights" / "flag.pt")
    p.add_argument(
        "--ablation-checkpoint",
        type=Path,
        default=ROOT / "export" / "weights" / "flag-ablation.pt",
        help="FLAG trained the other way round on intermediate supervision than the shipped model (Table 2)",
    )
    p.add_argument("--baselines", type=Path, default=ROOT / "export" / "weights" / "baselines.pt")
    p.add_argument("--temporal-checkpoint", type=Path,
                   default=ROOT / "export" / "weights" / "flag-temporal.pt",
                   help="temporal FLAG (flag_temporal_mu)")
    p.add_argument("--contacts", type=Path, default=ROOT / "export" / "weights" / "contacts.pt",
                   help="the contact net the planted rows read (without it: the interim kinematic estimate)")
    p.add_argument("--temporal-regressor", type=Path,
                   default=ROOT / "export" / "weights" / "temporal-regressor.pt",
                   help="the temporal baseline (temporal_regressor)")
    p.add_argument("--data", type=Path, default=ROOT / ".cache" / "dataset")
    p.add_argument("--split", default="test")
    p.add_argument("--train-split", default="train", help="split the nearest neighbour searches")
    p.add_argument("--body", type=Path, default=ROOT / "public" / "models" / "body.bin")
    p.add_argument("--out-md", type=Path, default=ROOT / "docs" / "results.md")
    p.add_argument("--out-json", type=Path, default=ROOT / "docs" / "results.json")
    p.add_argument("--img-dir", type=Path, default=ROOT / "docs" / "img")
    p.add_argument("--max-frames", type=int, default=80000,
                   help="subsample above this many frames (the default takes whole test clips)")
    p.add_argument("--window", type=int, default=64, help="consecutive frames per subsampled window")
    p.add_argument("--analysis-frames", type=int, default=2000, help="frames for NLL, latent and visibility")
    p.add_argument("--calibration-frames", type=int, default=1000)
    p.add_argument("--samples", type=int, default=16, help="draws from N(mu_H, Sigma_H) per frame")
    p.add_argument("--opt-frames", type=int, default=256)
    p.add_argument("--opt-iters", type=int, default=25)
    p.add_argument(
        "--companion",
        type=Path,
        default=ROOT / "docs" / "results-commercial.json",
        help="another model's results JSON whose main table the report includes, when it exists",
    )
    p.add_argument("--companion-title", default="Commercial-use model (no CC BY-NC data)")
    p.add_argument("--fit-iterations", type=int, default=LatentFitConfig.iterations, help="latent fit rounds")
    p.add_argument("--device-frames", type=int, default=16000,
                   help="frames (in windows) of the device scenarios' library_stream rows, the others on the "
                        "main table's (0: skip the device section)")
    p.add_argument("--standing-eye-rise", type=float, default=STANDING_EYE_RISE, metavar="M",
                   help="the device scenarios' height calibration: how far above the rest eyes the "
                        "model set's training bodies stand (device/xr.py STANDING_EYE_RISES)")
    p.add_argument("--height-sigma", type=float, default=HEIGHT_SIGMA, metavar="M",
                   help="the arm span calibration's height error for the model set's training bodies "
                        "(device/xr.py HEIGHT_SIGMAS)")
    p.add_argument("--device-only", action="store_true",
                   help="evaluate the device section alone into --out-json's existing results (the rest "
                        "kept), then rewrite --out-md")
    p.add_argument(
        "--report-only",
        action="store_true",
        help="rewrite --out-md from --out-json (and the companion's table) without evaluating again",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: torch's default)")
    return p


def _subset(split: Split, count: int, seed: int) -> Split:
    if len(split) <= count:
        return split
    rng = np.random.default_rng(seed)
    return split.take(np.sort(rng.choice(len(split), count, replace=False)))


def _learned_baselines(
    path: Path, model_sha: str, train_sha: str
) -> tuple[baseline_store.Baselines | None, dict[str, str]]:
    """Weights plus, per learned method that cannot run, the reason."""
    why: dict[str, str] = {}
    if not path.is_file():
        msg = f"no baseline weights at {display(path)}; run `python -m flag_avatar.baselines train`"
        return None, {"mlp_regressor": msg, "flag_mlp_latent": msg}
    b = baseline_store.load(path)
    if b.meta.get("train_sha256") != train_sha:
        msg = (
            f"{display(path)} was trained on a different train split than the one evaluated against "
            "(sha256 mismatch); retrain the baselines"
        )
        return None, {"mlp_regressor": msg, "flag_mlp_latent": msg}
    if b.regressor is None:
        why["mlp_regressor"] = f"{display(path)} holds no regressor"
    if b.latent is None:
        why["flag_mlp_latent"] = str(
            b.meta.get("latent", {}).get("missing", f"{display(path)} holds no latent MLP")
        )
    elif b.meta.get("flow_sha256") != model_sha:
        why["flag_mlp_latent"] = (
            f"the latent MLP in {display(path)} was trained against a different FLAG checkpoint "
            "(sha256 mismatch); retrain the baselines"
        )
    return b, why


def _training_records(
    args: argparse.Namespace, baselines: baseline_store.Baselines | None
) -> dict[str, dict[str, Any]]:
    """`train_steps` / `train_seconds` of each learned method, as its weights file recorded them."""
    out: dict[str, dict[str, Any]] = {}

    def record(steps: Any, seconds: Any, **extra: Any) -> dict[str, Any]:
        return {"train_steps": steps, "train_seconds": seconds, **extra}

    flag = training_record(args.checkpoint)
    if flag is not None:
        out["flag_mu"] = out["flag_zero"] = record(flag["steps"], flag["seconds"])
    if args.ablation_checkpoint.is_file() and (abl := training_record(args.ablation_checkpoint)) is not None:
        out[ablation_method(args.ablation_checkpoint)] = record(abl["steps"], abl["seconds"])
    if args.temporal_checkpoint.is_file() and (tf := training_record(args.temporal_checkpoint)) is not None:
        out["flag_temporal_mu"] = record(tf["steps"], tf["seconds"])
    if args.temporal_regressor.is_file():
        treg = temporal_store.load(args.temporal_regressor)[1].get("regressor", {})
        out["temporal_regressor"] = record(treg.get("steps"), treg.get("seconds"),
                                           selected_step=treg.get("selected_step"))
    if baselines is not None:
        reg = baselines.meta.get("regressor", {})
        if "steps" in reg:
            out["mlp_regressor"] = record(reg["steps"], reg.get("seconds"),
                                          selected_step=reg.get("selected_step"))
        lat = baselines.meta.get("latent", {})
        if "steps" in lat and flag is not None:
            # On top of the FLAG flow it decodes through.
            seconds = _sum(flag["seconds"], lat.get("seconds"))
            out["flag_mlp_latent"] = record(flag["steps"] + lat["steps"], seconds)
    return out


def _temporal_predictions(args: argparse.Namespace, full: Split, split: Split, indices: np.ndarray,
                          train_sha: str, why: dict[str, str]) -> dict[str, Prediction]:
    """Temporal FLAG and the temporal regressor, each frame's window from the whole split."""
    preds: dict[str, Prediction] = {}
    if args.temporal_checkpoint.is_file():
        preds["flag_temporal_mu"] = temporal.predict_flag_temporal(
            TemporalFlag.load(args.temporal_checkpoint), full, split, indices)
    else:
        why["flag_temporal_mu"] = (f"no checkpoint at {display(args.temporal_checkpoint)}; train one with "
                                   "`python -m flag_avatar.train --config temporal`")
    if not args.temporal_regressor.is_file():
        why["temporal_regressor"] = (f"no weights at {display(args.temporal_regressor)}; run "
                                     "`python -m flag_avatar.baselines temporal`")
        return preds
    model, meta = temporal_store.load(args.temporal_regressor)
    if meta.get("train_sha256") != train_sha:
        why["temporal_regressor"] = (f"{display(args.temporal_regressor)} was trained on a different train "
                                     "split (sha256 mismatch); retrain it")
        return preds
    preds["temporal_regressor"] = temporal.predict_temporal_regressor(model, full, split, indices)
    return preds


PLANTED = (("flag_mu_planted", "flag_mu"), ("flag_temporal_planted", "flag_temporal_mu"))


def _planted_predictions(args: argparse.Namespace, body: Kinematics, split: Split,
                         preds: dict[str, Prediction], why: dict[str, str]) -> dict[str, planted.Planted]:
    """The planted rows: each base method's poses streamed with feet: 'plant' on the labelled floor."""
    out: dict[str, planted.Planted] = {}
    if split.floor is None or split.contacts is None or split.yaw is None:
        for name, _ in PLANTED:
            why[name] = (f"{split.path.name} has no floor and contact labels (or no yaw/origin); rebuild the "
                         "dataset with `python -m flag_avatar.data build`")
        return out
    net = load_contacts(args.contacts) if args.contacts.is_file() else None
    source = f"the learned contact net {display(args.contacts)}" if net is not None else planted.KINEMATIC
    for name, base in PLANTED:
        pose = preds[base].pose if base in preds else None
        if pose is None:
            why[name] = f"no {base} poses to plant"
            continue
        out[name] = planted.plant_prediction(body, split, pose, net, source)
    return out


def _temporal_artifacts(args: argparse.Namespace) -> dict[str, str | None]:
    flag, reg = args.temporal_checkpoint, args.temporal_regressor
    return {"temporal_checkpoint": display(flag) if flag.is_file() else None,
            "temporal_sha256": sha256_file(flag) if flag.is_file() else None,
            "temporal_regressor": display(reg) if reg.is_file() else None}


def _device(args: argparse.Namespace, body: Kinematics, model: FlagModel, full: Split, main: np.ndarray,
            train_sha: str, log: Callable[[str], None]) -> dict | None:
    """The device section (evaluate/device.py): the temporal rows on the main table's frames `main`, the
    stream on --device-frames of the split; or None."""
    if args.device_frames <= 0 or not isinstance(body, BodyModel):
        return None
    flag = TemporalFlag.load(args.temporal_checkpoint) if args.temporal_checkpoint.is_file() else None
    regressor = None
    if args.temporal_regressor.is_file():
        reg, meta = temporal_store.load(args.temporal_regressor)
        regressor = reg if meta.get("train_sha256") == train_sha else None
    stream = select_frames(full, args.device_frames, args.window, args.seed + 4)
    return device.device_section(body, model, flag, regressor, full, main, stream.indices,
                                 LatentFitConfig(iterations=args.fit_iterations), args.seed, log,
                                 SetCalibration(args.standing_eye_rise, args.height_sigma))


def _sum(*xs: Any) -> float | None:
    return None if any(x is None for x in xs) else round(float(sum(xs)), 1)


def run(args: argparse.Namespace, log: Callable[[str], None] = print) -> dict:
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    stages = tqdm(total=13, desc="evaluate", unit="stage", file=sys.stderr)

    def stage(name: str, t0: float) -> None:
        timings[name] = round(time.perf_counter() - t0, 2)
        stages.set_postfix_str(name)
        stages.update(1)

    t0 = time.perf_counter()
    body: Kinematics = load_body(args.body)
    model: FlagModel = load_flag(args.checkpoint)
    model_sha = sha256_file(args.checkpoint)
    full_split = open_split(args.data, args.split)
    selection = select_frames(full_split, args.max_frames, args.window, args.seed)
    split = full_split.take(selection.indices)
    train = open_split(args.data, args.train_split)
    train_sha = split_sha256(train.path)
    baselines, why = _learned_baselines(args.baselines, model_sha, train_sha)
    ablation: FlagModel | None = None
    ablation_key = "flag_no_intermediate_supervision"
    if args.ablation_checkpoint.is_file():
        ablation = load_flag(args.ablation_checkpoint)
        ablation_key = ablation_method(args.ablation_checkpoint)
    else:
        why[ablation_key] = (
            f"no checkpoint at {display(args.ablation_checkpoint)}; "
            "train one with intermediate supervision off"
        )
    stage("load", t0)

    t0 = time.perf_counter()
    preds: dict[str, Prediction] = {
        "flag_mu": methods.predict_flag_mu(model, split),
        "flag_zero": methods.predict_flag_zero(model, split),
    }
    if baselines is not None and "flag_mlp_latent" not in why and baselines.latent is not None:
        preds["flag_mlp_latent"] = methods.predict_flag_mlp_latent(model, baselines.latent, split)
    if ablation is not None:
        preds[ablation_key] = methods.predict_flag_mu(ablation, split)
    stage("flag", t0)
    t0 = time.perf_counter()
    if baselines is not None and baselines.regressor is not None:
        preds["mlp_regressor"] = methods.predict_regressor(baselines.regressor, split)
    preds["nearest_neighbour"] = methods.predict_nearest(NearestNeighbour(train.obs, train.pose), split)
    preds["analytic_ik"] = methods.predict_ik(body, split)
    preds.update(_temporal_predictions(args, full_split, split, selection.indices, train_sha, why))
    stage("baselines", t0)
    t0 = time.perf_counter()
    flag_mu = preds["flag_mu"].pose
    assert flag_mu is not None
    preds.update(hands.predict(model, body, split, flag_mu, LatentFitConfig(iterations=args.fit_iterations)))
    stage("hands", t0)
    t0 = time.perf_counter()
    plants = _planted_predictions(args, body, split, preds, why)
    strip = None
    if "flag_temporal_planted" in plants and preds["flag_temporal_mu"].pose is not None:
        labels = {"gt": "ground truth", "free": "free: flag_temporal_mu",
                  "planted": "planted: flag_temporal_planted"}
        strip = planted.strip_data(body, split, preds["flag_temporal_mu"].pose,
                                   plants["flag_temporal_planted"], labels)
    stage("feet", t0)

    t0 = time.perf_counter()
    table: dict[str, dict] = {}
    frame_errors: dict[str, dict[str, np.ndarray]] = {}  # per-frame errors for the paired analysis
    # One of the two intermediate-supervision ablations applies: the one the shipped model is not.
    other = {"flag_no_intermediate_supervision", "flag_intermediate_supervision"} - {ablation_key}
    for name in (m for m in METHOD_ORDER if m not in other):
        if name in plants:
            base, pl = dict(PLANTED)[name], plants[name]
            row, frame_errors[name] = methods.score_with_frames(body, split, pl.pose, world=pl.world)
            row["ms_per_frame"] = 1000 * (preds[base].seconds + pl.seconds) / len(split)
            row["description"] = methods.DESCRIPTIONS[name]
            row.update(planted.contact_scores(pl, split))
            table[name] = row
        elif name in preds:
            p = preds[name]
            assert p.pose is not None
            row, frame_errors[name] = methods.score_with_frames(body, split, p.pose)
            row["ms_per_frame"] = 1000 * p.seconds / len(split)
            row["description"] = methods.DESCRIPTIONS[name]
            row["contact_f1"] = None  # no contact estimate of its own
            table[name] = row
        else:
            table[name] = {
                "missing": why.get(name, "not evaluated"),
                "description": methods.DESCRIPTIONS[name],
            }
    for name, record in _training_records(args, baselines).items():
        if "missing" not in table[name]:
            table[name].update(record)
    comparisons = paired.paired_analysis(frame_errors, split.clip_id, seed=args.seed)
    gt_fk = methods.joints_of(body, split.betas, split.pose.reshape(len(split), -1))
    consistency_mm = 1000 * float(mpjpe(root_relative(gt_fk), root_relative(split.joints)).mean())
    stage("scores", t0)

    t0 = time.perf_counter()
    sub = _subset(split, args.analysis_frames, args.seed + 1)
    nll_block, nll_raw = analyses.nll_analysis(model, sub, train.pose, args.seed)
    if ablation is not None:
        nll_block["ablation"] = analyses.nll_analysis(ablation, sub, train.pose, args.seed)[0]["categories"]
    stage("nll", t0)
    t0 = time.perf_counter()
    latent = analyses.latent_analysis(
        model, None if "flag_mlp_latent" in why or baselines is None else baselines.latent, sub, args.seed
    )
    stage("latent", t0)
    t0 = time.perf_counter()
    visibility = analyses.visibility_analysis(model, body, sub)
    stage("visibility", t0)
    t0 = time.perf_counter()
    calib, calib_raw = analyses.calibration_analysis(
        model, body, _subset(split, args.calibration_frames, args.seed + 2), args.samples, args.seed
    )
    stage("calibration", t0)
    t0 = time.perf_counter()
    optim = optimisation_analysis(
        model, body, _subset(split, args.opt_frames, args.seed + 3), FitConfig(iterations=args.opt_iters)
    )
    stage("optimisation", t0)
    t0 = time.perf_counter()
    device_block = _device(args, body, model, full_split, selection.indices, train_sha, log)
    stage("device", t0)

    t0 = time.perf_counter()
    results = {
        "split": args.split,
        "clips": int(len(np.unique(split.clip_id))),
        "frames": len(split),
        "commit": git_commit(),
        "model_sha256": model_sha,
        "methods": table,
        "paired": comparisons,
        "selection": {
            "split_frames": selection.total_frames,
            "split_clips": int(len(np.unique(full_split.clip_id))),
            "note": selection.note,
            "seed": args.seed,
        },
        "ground_truth": {
            "jitter": jitter(split.to_world(split.joints), split.clip_id, split.frame),
            "jitter_frame": "world" if split.yaw is not None else "canonical",
            "foot_skating_cm_s": foot_skating(split.to_world(split.joints), split.to_world(split.joints),
                                              split.clip_id, split.frame),
            "fk_consistency_mm": consistency_mm,
            **floor_metrics(split.joints, split.floor, split.contacts),
        },
        "artifacts": {
            "checkpoint": display(args.checkpoint),
            "ablation_checkpoint": display(args.ablation_checkpoint) if ablation is not None else None,
            "ablation_sha256": sha256_file(args.ablation_checkpoint) if ablation is not None else None,
            "baselines": display(args.baselines) if baselines is not None else None,
            "baselines_meta": None if baselines is None else baselines.meta,
            **_temporal_artifacts(args),
            "contacts": display(args.contacts) if args.contacts.is_file() else None,
            "contacts_sha256": sha256_file(args.contacts) if args.contacts.is_file() else None,
            "body": display(args.body),
            "body_sha256": sha256_file(args.body),
            "data": f"{args.split}.npz (nearest neighbour over {args.train_split}.npz, {len(train)} frames)",
        },
        "nll": nll_block,
        "latent": latent,
        "optimisation": optim,
        "visibility": visibility,
        "calibration": calib,
        "device": device_block,
    }
    images = plots.plots(results, {"nll": nll_raw, "calibration": calib_raw, "feet": strip}, args.img_dir)
    results["timing_s"] = {**timings, "total": round(time.perf_counter() - t_start, 2)}
    report.write_json(args.out_json, results)
    write_report(args, results, images)
    stage("report", t0)
    stages.close()
    log(
        f"wrote {display(args.out_json)}, {display(args.out_md)} and {len(images)} plots "
        f"in {results['timing_s']['total']:.0f} s"
    )
    return results


def write_report(args: argparse.Namespace, results: dict, images: dict[str, Path]) -> None:
    extra = None
    if args.companion is not None and args.companion.is_file() and args.companion != args.out_json:
        companion = json.loads(args.companion.read_text())
        extra = report.companion_section(companion, args.companion_title, display(args.companion))
    report.write_markdown(args.out_md, results, images, extra)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.report_only:
        if not args.out_json.is_file():
            print(f"error: --report-only: {display(args.out_json)} does not exist", file=sys.stderr)
            return 2
        write_report(args, json.loads(args.out_json.read_text()), plots.plot_paths(args.img_dir))
        log_path = display(args.out_md)
        print(f"wrote {log_path} from {display(args.out_json)}")
        return 0
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    if not args.checkpoint.is_file():
        # No model, no results: the report must only ever show measured figures.
        print(f"error: FLAG checkpoint not found: {display(args.checkpoint)}", file=sys.stderr)
        return 2
    if args.device_only:
        return device_only(args)
    run(args)
    return 0


def device_only(args: argparse.Namespace, log: Callable[[str], None] = print) -> int:
    """The device section again (after a change to the generator or the library's defaults), written into
    the existing --out-json when it is of the same model and split; the report rewritten from it."""
    if not args.out_json.is_file():
        print(f"error: --device-only: {display(args.out_json)} does not exist", file=sys.stderr)
        return 2
    results = json.loads(args.out_json.read_text())
    model_sha = sha256_file(args.checkpoint)
    if results.get("model_sha256") != model_sha or results.get("split") != args.split:
        print(f"error: --device-only: {display(args.out_json)} is of another model or split; evaluate in "
              "full", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    body = load_body(args.body)
    full = open_split(args.data, args.split)
    main = select_frames(full, args.max_frames, args.window, args.seed).indices
    train_sha = split_sha256(args.data / f"{args.train_split}.npz")
    results["device"] = _device(args, body, load_flag(args.checkpoint), full, main, train_sha, log)
    results.setdefault("timing_s", {})["device"] = round(time.perf_counter() - t0, 2)
    images = plots.plot_paths(args.img_dir)
    sweep = (results["device"] or {}).get("sweep")
    if sweep:
        plots.device_plot(sweep, images["device"])
    report.write_json(args.out_json, results)
    write_report(args, results, images)
    log(f"wrote the device section into {display(args.out_json)} and {display(args.out_md)}")
    return 0
