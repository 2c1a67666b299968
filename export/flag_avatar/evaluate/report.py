"""Writing results: JSON (atomic, NaN as null) and the Markdown page, one function per section."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from flag_avatar.body.skeleton import JOINT_NAMES, LOWER_BODY, UPPER_BODY
from flag_avatar.evaluate.discussion import PAPER, discussion
from flag_avatar.evaluate.formatting import big, fmt, interval
from flag_avatar.evaluate.methods import DESCRIPTIONS, METHOD_ORDER


def _clean(x: Any) -> Any:
    """JSON-safe: NaN/inf become null, numpy scalars become Python numbers."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def write_json(path: Path, results: dict) -> None:
    _atomic_write(path, (json.dumps(_clean(results), indent=1, allow_nan=False) + "\n").encode())


def _rel(path: Path, md: Path) -> str:
    return os.path.relpath(path, md.parent).replace(os.sep, "/")


PAIRED_METRICS = (
    ("mpjpe_full_cm", "full"),
    ("mpjpe_upper_cm", "upper"),
    ("mpjpe_lower_cm", "lower"),
    ("hand_error_cm", "hands"),
)


def _paired_section(block: dict | None) -> list[str]:
    if not block or not block["pairs"]:
        return []
    L = [
        "### Paired differences",
        "",
        f"Method a minus method b on the same frames (cm; negative: a is the more accurate), with a "
        f"{100 * block['level']:.0f} % interval from {block['replicates']} bootstrap replicates that "
        "resample whole clips (frames of a clip are not independent). The interval covers the choice of "
        "test clips, not the spread between training seeds. Last column: the share of clips on which a's "
        "full-body error is lower.",
        "",
        "| a - b | " + " | ".join(label for _, label in PAIRED_METRICS) + " | clips a lower |",
        "| --- |" + " ---: |" * (len(PAIRED_METRICS) + 1),
    ]
    for name, pair in block["pairs"].items():
        cells = [interval(pair[key]) if key in pair else "—" for key, _ in PAIRED_METRICS]
        full = pair["mpjpe_full_cm"]
        L.append(f"| `{name}` | " + " | ".join(cells)
                 + f" | {100 * full['clips_a_lower']:.0f} % of {full['clips']} |")
    return [*L, ""]


def _main_table(rows: dict[str, dict], gt: dict) -> list[str]:
    L = [
        "| method | upper MPJPE | full MPJPE | full MPJPE, head-aligned | lower MPJPE | hand error | jitter "
        "| foot skating | ms/frame | train steps | train min |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for m in METHOD_ORDER:
        r = rows.get(m, {"missing": ""})
        if "missing" in r:
            continue
        minutes = r["train_seconds"] / 60 if isinstance(r.get("train_seconds"), int | float) else None
        L.append(
            f"| `{m}` | {fmt(r['mpjpe_upper_cm'])} | {fmt(r['mpjpe_full_cm'])} | "
            f"{fmt(r['mpjpe_full_head_aligned_cm'])} | {fmt(r.get('mpjpe_lower_cm'))} | "
            f"{fmt(r['hand_error_cm'])} | {fmt(r['jitter'], 1)} | {fmt(r.get('foot_skating_cm_s'), 1)} | "
            f"{fmt(r['ms_per_frame'], 3)} | {fmt(r.get('train_steps'))} | {fmt(minutes, 1)} |"
        )
    L.append(f"| ground truth | 0 | 0 | 0 | 0 | 0 | {fmt(gt['jitter'], 1)} | "
             f"{fmt(gt.get('foot_skating_cm_s'), 1)} | | | |")
    return L


FEET_METRICS = (
    ("foot_skating_cm_s", "foot skating (cm/s)", 1),
    ("floor_penetration_cm", "floor penetration (cm)", 2),
    ("floor_below_2cm_share", "frames > 2 cm below", 3),
    ("foot_float_cm", "foot float (cm)", 2),
    ("contact_f1", "contact F1", 3),
    ("mpjpe_full_cm", "full MPJPE", 2),
    ("mpjpe_lower_cm", "lower MPJPE", 2),
    ("jitter", "jitter", 1),
)


def _feet_section(results: dict, images: dict[str, Path], path: Path) -> list[str]:
    """Feet on the ground: skating, the floor and contacts of every method, planted against free."""
    rows, gt = results["methods"], results["ground_truth"]
    present = [m for m in METHOD_ORDER if "missing" not in rows.get(m, {"missing": ""})]
    if not present or all(rows[m].get("floor_penetration_cm") is None for m in present):
        return []
    L = [
        "## Feet on the ground",
        "",
        "The planted rows stream a model as the library does with `solve(..., { feet: 'plant' })`: a foot "
        "in contact (by the learned contact net on the solved body) is held where it touched down, on the "
        "floor, by a two-bone leg IK; the body lowers rather than over-stretch a planted leg; every sole "
        "point stays above the floor (`flag_avatar.feet.plant`, the library's planter to 1e-5 m).",
        "",
        "| method | " + " | ".join(label for _, label, _ in FEET_METRICS) + " |",
        "| --- |" + " ---: |" * len(FEET_METRICS),
    ]
    for m in present:
        L.append(f"| `{m}` | " + " | ".join(fmt(rows[m].get(k), d) for k, _, d in FEET_METRICS) + " |")
    L.append("| ground truth | " + " | ".join(
        "0" if k.startswith("mpjpe") else fmt(gt.get(k), d) for k, _, d in FEET_METRICS) + " |")
    sources = {rows[m].get("contact_source") for m in present} - {None}
    if sources:
        L += ["", "Contacts of the planted rows: " + ", ".join(sorted(sources)) + "."]
    if images.get("feet") is not None and images["feet"].is_file():
        L += ["", f"![planted feet]({_rel(images['feet'], path)})"]
    return [*L, ""]


def companion_section(companion: dict, title: str, source: str) -> list[str]:
    """The main table of another model's results (same schema), e.g. the commercial-use model."""
    return [
        f"## {title}",
        "",
        f"From `{source}` (same evaluation, {companion['frames']} frames of its own {companion['split']} "
        f"split; model `{companion['artifacts']['checkpoint']}`).",
        "",
        *_main_table(companion["methods"], companion["ground_truth"]),
        "",
    ]


def _intro(results: dict) -> list[str]:
    """The title and what was measured, on which data and model."""
    sel = results["selection"]
    L: list[str] = []
    L += [
        "# Results",
        "",
        f"Measured by `python -m flag_avatar.evaluate --split {results['split']}` at commit "
        f"`{results['commit'][:12]}` on the **{results['split']}** split: {results['frames']} frames from "
        f"{results['clips']} clips ({sel['note']}; the split has {sel['split_frames']} frames in "
        f"{sel['split_clips']} clips, none of them seen in training). "
        f"Model `{results['artifacts']['checkpoint']}`, sha256 `{results['model_sha256'][:16]}…`. "
        "Every figure on this page was produced by that command; `docs/results.json` holds all of them.",
        "",
    ]
    return L


def _metrics_section(results: dict) -> list[str]:
    """What each metric measures."""
    L: list[str] = []
    L += [
        "## Metrics",
        "",
        "- **MPJPE (cm)**: mean Euclidean distance between predicted and true 3D joints of the 22-joint "
        "skeleton, averaged over joints and frames. *Root-relative* (the paper's protocol): both skeletons "
        "translated so the pelvis is at the origin. *Head-aligned*: the predicted body translated so its "
        "head joint sits at the observed head, compared with the true joints in the canonical headset frame "
        "(what the wearer sees). Every method gets the true betas.",
        "- **Upper body** = " + ", ".join(JOINT_NAMES[j] for j in UPPER_BODY) + " (13 joints; the pelvis is "
        "excluded because root-relative it is zero). **Full body** = all 22 joints. **Lower** (legs) = "
        + ", ".join(JOINT_NAMES[j] for j in LOWER_BODY)
        + ".",
        "- **Hand error (cm)**: distance between the head-aligned predicted wrists and the observed wrist "
        "positions, mean of both hands.",
        "- **Jitter (m/s^2)**: mean magnitude of the joints' acceleration, the second finite difference "
        "of head-aligned joint positions over three consecutive frames of one clip times 30^2 (30 fps), "
        "averaged over joints and over every such triple in the evaluated frames. "
        + (
            "Positions are first taken back to the clip's world frame (the dataset's per-frame yaw and "
            "origin undo the head-centred canonical frame, which moves with the head)."
            if results["ground_truth"].get("jitter_frame") == "world"
            else "Positions are in the per-frame canonical frame (the split has no yaw/origin to undo it)."
        ),
        "- **Foot skating (cm/s)**: mean horizontal speed of the head-aligned predicted ankles and toes, in "
        "the world frame, over the consecutive frame pairs where the true joint is on the ground (slower "
        "than 0.1 m/s horizontally and within 5 cm of its lowest height in the clip). The ground truth's "
        "own residual speed under that rule is its row.",
        "- **Floor penetration (cm)**: mean over frames of how far the lowest sole point (ankles 7.7 cm and "
        "toes 2.7 cm below their joints, the shipped body's sole) of the head-aligned body is below the "
        "clip's floor (the true body's lowest sole point over the clip), 0 when above; **below 2 cm**: "
        "the share of frames more than 2 cm below it. **Foot float (cm)**: the height of a foot's lowest "
        "sole point above the floor (0 when below) over the frames where the true foot (ankle or toe) is "
        "on the ground. **Contact F1**: per foot, of the contacts a method estimates (probability at least "
        "0.5) against the ground-truth contacts (ankle or toe), mean of both feet, on every evaluated frame "
        "of the planted rows; methods without a contact estimate have none.",
        "- **Planted rows** are scored where the planted body stands: planting moves it (the body "
        "lowers to keep a planted leg within its length), so they are not head-aligned again; every other "
        "row is.",
        "- **Temporal methods** read each frame's window from the frames before it in its clip (the "
        "whole split, as a stream delivers them; frames after it never), so they see the same history "
        "whether or not the frame's neighbours are in the evaluated selection.",
        "",
    ]
    return L


def _main_section(results: dict, images: dict[str, Path], path: Path) -> list[str]:
    """The main table, the methods in it, the paper's figures, errors by source and per joint."""
    rows = results["methods"]
    L: list[str] = []
    L += [
        "## Main table",
        "",
        *_main_table(rows, results["ground_truth"]),
    ]
    L += ["", "Methods:", ""]
    listed = [m for m in METHOD_ORDER if m in rows]
    L += [f"- `{m}`: {DESCRIPTIONS[m]}." for m in listed if "missing" not in rows[m]]
    missing = [
        f"- `{m}` ({DESCRIPTIONS[m]}): not evaluated — {rows[m]['missing']}"
        for m in listed
        if "missing" in rows[m]
    ]
    if missing:
        L += ["", "Not in the table:", "", *missing]
    L += [
        "",
        "For reference, the paper's AMASS numbers (root-relative, cm; a different dataset and body): "
        + "; ".join(f"{k} upper {v['mpjpe_upper_cm']}, full {v['mpjpe_full_cm']}" for k, v in PAPER.items())
        + ".",
        "",
    ]
    sources = next((list(r["by_source"]) for r in rows.values() if "by_source" in r), [])
    if sources:
        counts = next(r["by_source"] for r in rows.values() if "by_source" in r)
        L += [
            "### By source",
            "",
            "Upper / full MPJPE (cm, root-relative) per mocap source of the evaluated frames.",
            "",
            "| method | " + " | ".join(f"{s} ({counts[s]['frames']} frames)" for s in sources) + " |",
            "| --- |" + " ---: |" * len(sources),
        ]
        for m in METHOD_ORDER:
            by = rows.get(m, {}).get("by_source")
            if by:
                cells = [f"{fmt(by[s]['mpjpe_upper_cm'])} / {fmt(by[s]['mpjpe_full_cm'])}" for s in sources]
                L.append(f"| `{m}` | " + " | ".join(cells) + " |")
        L.append("")
    L += [f"![per-joint error]({_rel(images['per_joint'], path)})", ""]
    return L


def _likelihood_section(results: dict, images: dict[str, Path], path: Path) -> list[str]:
    """Paper Table 3: NLL of true, manipulated and noise poses."""
    L: list[str] = []
    nll = results["nll"]
    L += [
        "## Likelihood of true, manipulated and noise poses (paper Table 3)",
        "",
        f"Negative log-likelihood under the flow, {nll['frames']} frames, each pose scored under its own "
        "frame's observation. RD = (NLL - NLL of the true poses) / |NLL of the true poses|, from the means "
        "(as in the paper) and from the medians (robust to the few poses whose NLL explodes far from the "
        "data).",
        "",
        "| poses | mean NLL | median NLL | RD (means) | RD (medians) |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for k, s in nll["categories"].items():
        L.append(
            f"| {k.replace('_', ' ')}: {nll['definitions'][k]} | {big(s['mean'])} | {big(s['median'])} | "
            f"{big(s['rd'], 2)} | {big(s['rd_median'], 2)} |"
        )
    if "ablation" in nll:
        L += [
            "",
            "The Table 2 ablation model (mean / median NLL): "
            + "; ".join(
                f"{k.replace('_', ' ')} {big(s['mean'])} / {big(s['median'])}"
                for k, s in nll["ablation"].items()
            )
            + ".",
        ]
    L += ["", f"![NLL histograms]({_rel(images['nll'], path)})", ""]
    return L


def _latent_section(results: dict) -> list[str]:
    """Paper Table 5: latent codes against the oracle z*."""
    L: list[str] = []
    lat = results["latent"]
    sk = lat["sinkhorn"]
    L += [
        "## Latent codes vs the oracle z* (paper Table 5)",
        "",
        f"z* = f(true pose; c) for {lat['frames']} frames (mean |z*| = {lat['z_star_norm']:.2f}). Cosine "
        "similarity (undefined for z = 0), mean L2 distance, and the debiased entropic Sinkhorn divergence "
        f"between the set of codes and the set of z* ({sk['frames']} frames in batches of {sk['batch']}, "
        f"eps = {sk['eps']}, squared "
        "Euclidean cost; 0 for identical sets).",
        "",
        "| latent | cosine to z* | L2 to z* | Sinkhorn to z* |",
        "| --- | ---: | ---: | ---: |",
    ]
    labels = {
        "mu_H": "mu_H (LRA)",
        "zero": "0",
        "sample_H": "sample from N(mu_H, Sigma_H)",
        "mlp": "MLP on x_H",
    }
    for k, c in lat["choices"].items():
        L.append(f"| {labels.get(k, k)} | {fmt(c['cosine'], 3)} | {fmt(c['l2'])} | {fmt(c['sinkhorn'])} |")
    L.append("")
    return L


def _optimisation_section(results: dict, images: dict[str, Path], path: Path) -> list[str]:
    """Paper Fig. 7: FLAG as a prior for fitting."""
    L: list[str] = []
    opt = results["optimisation"]
    L += [
        "## FLAG as a prior for fitting (paper Fig. 7)",
        "",
        f"{opt['frames']} frames, {opt['iterations']} iterations. Objective: {opt['objective']}. "
        f"{opt['optimizer']}.",
        "",
        "| run | MPJPE at start | after 5 | after 10 | at end |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for k, c in opt["curves"].items():
        v = c["mpjpe_full_cm"]
        L.append(
            f"| {k.replace('_', ' ')} | {fmt(v[0])} | {fmt(v[min(5, len(v) - 1)])} | "
            f"{fmt(v[min(10, len(v) - 1)])} | {fmt(v[-1])} |"
        )
    L += ["", f"![MPJPE vs iterations]({_rel(images['optimisation'], path)})", ""]
    return L


def _visibility_section(results: dict) -> list[str]:
    """Errors with one or both hands hidden."""
    L: list[str] = []
    vis = results["visibility"]
    L += [
        "## Partial hand visibility",
        "",
        "A hidden hand's observation rows are zeroed and flagged as not tracked; the hidden-hand error is "
        "the distance from the predicted to the true (unseen) wrist.",
        "",
        "| hands tracked | method | upper MPJPE | full MPJPE | visible-hand error | hidden-hand error |",
        "| --- | --- | ---: | ---: | ---: | ---: |",
    ]
    for case, per in vis.items():
        for m, r in per.items():
            L.append(
                f"| {case.replace('_', ' ')} | `{m}` | {fmt(r['mpjpe_upper_cm'])} | "
                f"{fmt(r['mpjpe_full_cm'])} | {fmt(r['hand_error_visible_cm'])} | "
                f"{fmt(r['hand_error_hidden_cm'])} |"
            )
    L.append("")
    return L


def _device_section(results: dict, images: dict[str, Path], path: Path) -> list[str]:
    """The shipped streaming configurations on device-realistic input."""
    dev = results.get("device")
    if not dev:
        return []
    L = [
        "## Device-realistic input",
        "",
        "The rows above read ideal input: the head and wrist joints of the mocap body, exact, with the true "
        "body shape. Here the same test clips reach the models the way a headset delivers them "
        "(`flag_avatar.device.generator`, seeded): the WebXR viewer at the body's eye midpoint; Quest-style "
        "controllers through the inverse of the library's grip table, each clip held a little off (1.5 cm "
        "per axis and 5 degrees); or hand-tracking wrists that vanish outside the cameras' view; tracking "
        "noise (head 1 mm, hands 2 mm, 0.5 degrees; hand tracking 5 mm and 2 degrees) at 72 or 90 Hz with "
        "1 ms of timestamp jitter; and the body calibrated from the standing viewer height, not the true "
        "shape. The library's default viewer-to-head offset is applied (`*_no_offset`: the viewer taken "
        "as the head joint, as the library did before; `controllers_true_body`: the controllers with the "
        "true shape given, which says what the unknown body costs; `controllers_arm_span`: the body "
        "calibrated from the standing height and the arm span of a T-pose held for 2 s, read from the "
        "controllers held as in the clip, each arm up to a few degrees off and its elbow a little bent: "
        "`ArmSpanCalibration`). The shipped sets were trained on "
        "ideal input: these are the figures before any training for devices. `library_stream` is the "
        "default set with "
        "the stream fit (fit: 'latent+ik'). Hand error: to the hands the library was given (the "
        "IK reaches them) and to the true wrists (where the hands really are); visible: over tracked hands.",
        "",
        f"`flag_temporal_mu` and `temporal_regressor` on the main table's {dev['frames']} frames (so `ideal` "
        f"is its figure), `library_stream` on {dev.get('stream_frames', dev['frames'])} of them in windows "
        f"(its latent fit is slow); seed {dev['seed']}.{_calibration_note(dev)}",
        "",
        "| scenario | method | full | upper | lower | hand (given) | hand (true) | hand (tracked) | jitter "
        "m/s² | hands tracked |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, sc in dev["scenarios"].items():
        share = "/".join(f"{100 * v:.0f}%" for v in sc["hands_tracked_share"])
        for m, r in sc["methods"].items():
            L.append(f"| {name} | `{m}` | {fmt(r['mpjpe_full_cm'])} | {fmt(r['mpjpe_upper_cm'])} | "
                     f"{fmt(r['mpjpe_lower_cm'])} | {fmt(r['hand_error_cm'])} | "
                     f"{fmt(r['hand_error_true_cm'])} | "
                     f"{fmt(r.get('hand_error_visible_cm'))} | {fmt(r['jitter'], 2)} | {share} |")
    L.append("")
    if "device" in images:
        L += [f"![robustness sweep]({_rel(images['device'], path)})", "",
              "The sweep varies one perturbation of the controllers scenario at a time (noise on head and "
              "hands alike; the hold error per axis).", ""]
    return L


def _calibration_note(dev: dict) -> str:
    """What the controllers' height calibration missed of the true height, where the section says."""
    sc = dev["scenarios"].get("controllers", {})
    if sc.get("height_error_cm") is None:
        return ""
    rise = dev.get("standing_eye_rise")
    used = f" with a standing eye rise of {100 * rise:+.2f} cm" if rise is not None else ""
    note = (f" The height calibration{used} misses the true height by {fmt(sc['height_error_abs_cm'])} cm "
            f"on average ({fmt(sc['height_error_cm'])} cm signed)")
    span = dev["scenarios"].get("controllers_arm_span", {})
    if span.get("height_error_cm") is not None:
        sigma = dev.get("height_sigma")
        trust = f" (the height taken as {100 * sigma:.1f} cm uncertain)" if sigma is not None else ""
        note += (f"; with the arm span{trust} the calibrated body's height misses it by "
                 f"{fmt(span['height_error_abs_cm'])} cm ({fmt(span['height_error_cm'])} cm signed)")
    return note + "."


def _calibration_section(results: dict, images: dict[str, Path], path: Path) -> list[str]:
    """Whether Sigma_H tracks the error."""
    L: list[str] = []
    cal = results["calibration"]
    best_key = next(k for k in cal if k.startswith("mpjpe_full_best_of_"))
    L += [
        "## Does Sigma_H track the error? (calibration)",
        "",
        f"{cal['frames']} frames, {cal['samples']} draws each from N(mu_H, Sigma_H). A joint's predicted "
        "spread is the RMS distance of its sampled positions from their mean; binned by spread decile "
        "against the actual error of the z = mu_H pose. Spearman rho (joint spread vs error): "
        f"{fmt(cal['spearman_joint_spread_vs_error'])}; per frame (mean sigma vs MPJPE): "
        f"{fmt(cal['spearman_frame_sigma_vs_mpjpe'])}. Full-body MPJPE: z = mu_H "
        f"{fmt(cal['mpjpe_full_mu_cm'])} cm, a random sample {fmt(cal['mpjpe_full_sample_mean_cm'])} cm, "
        f"best of {cal['samples']} samples {fmt(cal[best_key])} cm.",
        "",
        f"![calibration]({_rel(images['calibration'], path)})",
        "",
    ]
    return L


def _discussion_section(results: dict) -> list[str]:
    return ["## Discussion", "", *discussion(results), ""]


def _reproduce_section(results: dict) -> list[str]:
    """The commands that produced the page."""
    L: list[str] = []
    L += [
        "## Reproduce",
        "",
        "```sh",
        "# the regressor: a grid on validation, then the best setting, source-balanced, for longer, with a",
        "# running average of its weights (seeds 0 and 1; 1 won on validation); the wrist weight FLAG ships",
        "# (10) and a 12,000-step budget were tried too and lost on validation",
        "python -m flag_avatar.baselines train --hidden 512 1024 --weight-decay 0 1e-4 \\",
        "    --augment on off --minutes 4",
        "python -m flag_avatar.baselines train --hidden 1024 --augment on --source-balance 0.5 \\",
        "    --minutes 12 --max-steps 4000 --ema 0.999 --seed 1 --no-latent",
        "python -m flag_avatar.baselines train --keep-regressor --minutes 4   # the MLP latent (flag.pt)",
        "# the temporal regressor, with the joint weight the temporal set ships (10; 5 and 1 lost)",
        "python -m flag_avatar.baselines temporal --w-joints 10",
        "# candidates side by side on validation, the figures the choices were made by",
        "python -m flag_avatar.evaluate.select --flag RUN/model.pt ... --regressor BASELINES.pt ...",
        "python -m flag_avatar.evaluate.select --flag export/weights/flag.pt --fit default prior=origin",
        f"python -m flag_avatar.evaluate --checkpoint {results['artifacts']['checkpoint']} "
        f"--data .cache/dataset --split {results['split']}",
        "```",
        "",
        "Stage timings: " + ", ".join(f"{k} {v:.0f} s" for k, v in results["timing_s"].items()) + ".",
        "",
    ]
    return L


def write_markdown(path: Path, results: dict, images: dict[str, Path],
                   extra: list[str] | None = None) -> None:
    """The results page, section by section; `extra` (e.g. `companion_section`) goes before the
    discussion."""
    L = [
        *_intro(results),
        *_metrics_section(results),
        *_main_section(results, images, path),
        *_feet_section(results, images, path),
        *_paired_section(results.get("paired")),
        *_likelihood_section(results, images, path),
        *_latent_section(results),
        *_optimisation_section(results, images, path),
        *_visibility_section(results),
        *_device_section(results, images, path),
        *_calibration_section(results, images, path),
        *(extra or []),
        *_discussion_section(results),
        *_reproduce_section(results),
    ]
    _atomic_write(path, "\n".join(L).encode())
