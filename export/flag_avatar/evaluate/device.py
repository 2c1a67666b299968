"""The evaluation's `device` section: the shipped streaming configurations on device-realistic input
(flag_avatar.device.generator): `ideal` (today's protocol), `controllers` (Quest-style controllers, the
viewer at the eyes, the body calibrated from the standing height) and `hand_tracking` (wrists that drop
out of the cameras' view), each also without the library's default viewer offset (`*_no_offset`, the
viewer taken as the head joint, as the library did before it had one); and the controllers with the true
body shape given (`controllers_true_body`), which says what the height calibration leaves unknown, and
with the body calibrated from the height and a T-pose's arm span (`controllers_arm_span`).

Rows: `flag_temporal_mu`, `library_stream` (the default set with the library's stream fit, fit:
'latent+ik': the latent fit warm-started frame to frame, then the arm IK; hidden hands are neither fitted
nor reached) and `temporal_regressor`. MPJPE full/upper/lower as the main table; `hand_error_cm` against
the hands the library was given (the tracked ones), `hand_error_true_cm` against the true wrists (every
frame: where the user's hands really are), jitter on the world joints."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, replace

import numpy as np
import torch

from flag_avatar.baselines.temporal import TemporalRegressor
from flag_avatar.body.kinematics import head_aligned
from flag_avatar.body.model import BodyModel
from flag_avatar.body.skeleton import LEFT_WRIST, RIGHT_WRIST
from flag_avatar.data.split import Split
from flag_avatar.device.calibration import heights_of
from flag_avatar.device.generator import (
    CONTROLLERS,
    DEFAULT_CALIBRATION,
    HAND_TRACKING,
    IDEAL,
    DeviceSplit,
    Scenario,
    SetCalibration,
    device_split,
)
from flag_avatar.evaluate import hands, methods, temporal
from flag_avatar.evaluate.methods import joints_of
from flag_avatar.hands.latent_fit import LatentFitConfig
from flag_avatar.model.flag import FlagModel as TemporalFlag
from flag_avatar.model.surface import FlagModel

SCENARIOS: tuple[Scenario, ...] = (
    IDEAL,
    CONTROLLERS,
    replace(CONTROLLERS, name="controllers_no_offset", offset="none"),
    # What the unknown body costs: the controllers with the true shape given, as ideal input has it.
    replace(CONTROLLERS, name="controllers_true_body", body="true"),
    HAND_TRACKING,
    replace(HAND_TRACKING, name="hand_tracking_no_offset", offset="none"),
    # The body calibrated from the standing height and a T-pose's arm span (ArmSpanCalibration).
    replace(CONTROLLERS, name="controllers_arm_span", arm_span=True),
)
# The robustness sweep: the controllers scenario with one perturbation varied, the others as there.
NOISE_MM = (0.0, 2.0, 5.0, 10.0)  # tracking noise of the head and the hands
HOLD_CM = (0.0, 2.0, 5.0)  # per-clip hold error of the controllers
COLUMNS = ("mpjpe_full_cm", "mpjpe_upper_cm", "mpjpe_lower_cm", "hand_error_cm", "jitter")


def _row(body: BodyModel, split: Split, pose: torch.Tensor, vis: torch.Tensor, true_wrists: torch.Tensor,
         seconds: float) -> dict:
    row, _ = methods.score_with_frames(body, split, pose, vis)
    out = {c: row[c] for c in COLUMNS}
    placed = head_aligned(joints_of(body, split.betas, pose), split.obs)
    wrists = placed[:, [LEFT_WRIST, RIGHT_WRIST]]
    out["hand_error_true_cm"] = 100 * float((wrists - true_wrists).norm(dim=-1).mean())
    if "hand_error_visible_cm" in row:
        out["hand_error_visible_cm"] = row["hand_error_visible_cm"]
    out["ms_per_frame"] = 1000 * seconds / len(split)
    out["frames"] = len(split)
    return out


def _frames(dev: DeviceSplit, idx: np.ndarray) -> tuple[Split, torch.Tensor, torch.Tensor]:
    at = torch.as_tensor(idx)
    return dev.split.take(idx), dev.visible[at], dev.true_wrists[at]


def device_section(body: BodyModel, model: FlagModel, temporal_flag: TemporalFlag | None,
                   regressor: TemporalRegressor | None, full: Split, indices: np.ndarray,
                   stream_indices: np.ndarray, fit: LatentFitConfig, seed: int = 0,
                   log: Callable[[str], None] = print,
                   calibration: SetCalibration = DEFAULT_CALIBRATION) -> dict:
    """Every scenario's rows: the temporal ones (and the sweep) on the frames `indices` of `full` (the main
    table's, so that `ideal` is its figure), `library_stream` on `stream_indices` (the latent fit is slow:
    a subset in windows); windows and the fit's warm start from the whole split, each scenario's
    observations drawn with `seed`, the bodies calibrated as the model set's `calibration` says. Every row
    says how many frames it is on."""
    out: dict = {"seed": seed, "frames": int(len(indices)), "stream_frames": int(len(stream_indices)),
                 "standing_eye_rise": calibration.standing_eye_rise, "height_sigma": calibration.height_sigma,
                 "scenarios": {}}
    true_heights = heights_of(body, full.betas.numpy()[indices])
    for k, sc in enumerate(SCENARIOS):
        sc = calibration.on(sc)
        t0 = time.perf_counter()
        dev = device_split(full, body, sc, seed + k)
        vis_all = dev.visible
        rows: dict[str, dict] = {}

        split, vis, truth = _frames(dev, indices)
        if temporal_flag is not None:
            p = temporal.predict_flag_temporal(temporal_flag, dev.split, split, indices, visible=vis_all)
            rows["flag_temporal_mu"] = _row(body, split, p.pose, vis, truth, p.seconds)
        if regressor is not None:
            p = temporal.predict_temporal_regressor(regressor, dev.split, split, indices, visible=vis_all)
            rows["temporal_regressor"] = _row(body, split, p.pose, vis, truth, p.seconds)
        s_split, s_vis, s_truth = _frames(dev, stream_indices)
        t1 = time.perf_counter()
        fitted = hands.fit_latent_stream(model, body, s_split, fit, s_vis)
        stream = hands.ik_on(body, s_split, fitted, s_vis)
        rows["library_stream"] = _row(body, s_split, stream, s_vis, s_truth, time.perf_counter() - t1)
        h = dev.height[indices]
        miss = h - true_heights  # calibrated less true height
        out["scenarios"][sc.name] = {
            "scenario": {k2: (list(v) if isinstance(v, tuple) else v) for k2, v in asdict(sc).items()},
            "hands_tracked_share": [float(v) for v in vis.mean(0)],
            "calibrated_height_m": None if np.isnan(h).all() else float(np.nanmean(h)),
            # What the calibration misses of the true height, over the frames: mean and mean absolute, cm.
            "height_error_cm": None if np.isnan(h).all() else float(100 * np.nanmean(miss)),
            "height_error_abs_cm": None if np.isnan(h).all() else float(100 * np.nanmean(np.abs(miss))),
            "methods": rows,
        }
        scores = ", ".join(f"{m} {r['mpjpe_full_cm']:.3f}" for m, r in rows.items())
        log(f"device {sc.name}: {scores} ({time.perf_counter() - t0:.0f} s)")
    if temporal_flag is not None:
        out["sweep"] = robustness_sweep(body, temporal_flag, full, indices, seed, calibration)
    return out


def robustness_sweep(body: BodyModel, temporal_flag: TemporalFlag, full: Split, indices: np.ndarray,
                     seed: int, calibration: SetCalibration = DEFAULT_CALIBRATION) -> dict:
    """flag_temporal_mu's full-body MPJPE and true hand error on the controllers scenario as the tracking
    noise (NOISE_MM, head and hands alike) or the hold error (HOLD_CM) grows, the rest as there."""
    def score(sc: Scenario) -> dict:
        dev = device_split(full, body, calibration.on(sc), seed)
        split = dev.split.take(indices)
        p = temporal.predict_flag_temporal(temporal_flag, dev.split, split, indices, visible=dev.visible)
        r = _row(body, split, p.pose, dev.visible[torch.as_tensor(indices)],
                 dev.true_wrists[torch.as_tensor(indices)], p.seconds)
        return {"mpjpe_full_cm": r["mpjpe_full_cm"], "hand_error_true_cm": r["hand_error_true_cm"],
                "jitter": r["jitter"]}

    return {
        "method": "flag_temporal_mu",
        "noise_mm": {f"{v:g}": score(replace(CONTROLLERS, head_noise_mm=v, hand_noise_mm=v))
                     for v in NOISE_MM},
        "hold_cm": {f"{v:g}": score(replace(CONTROLLERS, hold_cm=v)) for v in HOLD_CM},
    }
