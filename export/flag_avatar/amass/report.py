"""The results page of a protocol run: our methods in the literature's columns, with the papers' rows
for comparison, each with its source."""

from __future__ import annotations

import math
from typing import Any

from flag_avatar.amass.metrics import METRICS, UNITS
from flag_avatar.amass.score import METHODS

HEADERS = {"mpjre": "MPJRE", "mpjpe": "MPJPE", "mpjve": "MPJVE", "jitter": "Jitter", "hand_pe": "Hand PE",
           "upper_pe": "Upper PE", "lower_pe": "Lower PE", "root_pe": "Root PE"}
QUOTED = "MPJPE as the paper's protocol-1 figure is commonly quoted; not checked against the paper here"
SAGE_TABLE = ("SAGE's protocol-1 table (Feng et al., CVPR 2024, Tab. 1), as a stored summary of that paper "
              "quotes it; not checked against the paper here")
# Protocol 1 figures of the papers. Only what a source we could read gives; None: not verified.
LITERATURE: dict[str, list[dict[str, Any]]] = {
    "protocol1": [
        {"method": "FLAG (Aliakbarian et al., CVPR 2022)", "mpjpe": 4.96, "source": QUOTED},
        {"method": "AvatarPoser (Jiang et al., ECCV 2022)", "mpjpe": 4.18, "source": QUOTED},
        {"method": "HMD-Poser (Dai et al., CVPR 2024), released checkpoint", "mpjpe": 3.15, "source": QUOTED},
        {"method": "KineST", "mpjpe": 2.86, "source": QUOTED},
        {"method": "AGRoL, offline (Du et al., CVPR 2023)", "mpjre": 2.66, "mpjpe": 3.71, "lower_pe": 6.84,
         "jitter": 7.26, "source": SAGE_TABLE},
        {"method": "AvatarJLM (Zheng et al., NeurIPS 2023)", "mpjre": 2.90, "mpjpe": 3.35, "lower_pe": 6.14,
         "jitter": 8.39, "source": SAGE_TABLE},
        {"method": "SAGE (Feng et al., CVPR 2024)", "mpjre": 2.53, "mpjpe": 3.28, "lower_pe": 6.01,
         "jitter": 6.55, "source": SAGE_TABLE},
    ],
}


def _cell(value: Any) -> str:
    if value is None:
        return "n/v"
    if isinstance(value, float) and math.isnan(value):
        return "-"
    return f"{value:.2f}"


def _header() -> list[str]:
    cols = " | ".join(f"{HEADERS[m]} ({UNITS[m]})" for m in METRICS)
    return [f"| method | {cols} | source |", "| --- |" + " ---: |" * len(METRICS) + " --- |"]


def literature_table(protocol: str) -> list[str]:
    rows = LITERATURE.get(protocol, [])
    if not rows:
        return [f"No published figures for {protocol} are recorded here (none verified)."]
    lines = _header()
    for r in rows:
        cells = " | ".join(_cell(r.get(m)) for m in METRICS)
        lines.append(f"| {r['method']} | {cells} | {r['source']} |")
    lines.append("")
    lines.append("n/v: the paper reports the column, but no source we could read here gives its value.")
    return lines


def results_markdown(results: dict[str, Any]) -> str:
    """results.md of one run (`run.run`'s dictionary)."""
    protocol = results["protocol"]
    files, frames = results["files"], results["dataset"]
    lines = [
        f"# AMASS {protocol}",
        "",
        f"Lists: {results['lists']}. Files: {files['train']} train, {files['val']} validation (every 20th "
        f"training file), {files['test']} test; {frames['test']['frames']} test frames at "
        f"{results['fps']:g} fps in {results['test_clips']} sequences. Metrics as AGRoL's code defines "
        "them (docs/amass.md), per sequence, then the mean over sequences; the body's mean shape.",
        "",
        "## Ours",
        "",
        *_header(),
    ]
    for name, figures in results["methods"].items():
        cells = " | ".join(_cell(figures[m]) for m in METRICS)
        lines.append(f"| {name}: {METHODS[name]} | {cells} | this run |")
    gt = {m: (results["ground_truth"]["jitter"] if m == "jitter" else float("nan")) for m in METRICS}
    lines.append("| ground truth | " + " | ".join(_cell(gt[m]) for m in METRICS) + " | this run |")
    for name, why in results["missing"].items():
        lines.append(f"| {name}: not run ({why}) |" + " |" * len(METRICS) + " |")
    lines += ["", "## Published", "", *literature_table(protocol), "",
              "## Run", "",
              f"Device: {results['device']}. Wall seconds: "
              + ", ".join(f"{k} {v:g}" for k, v in results["seconds"].items()) + ".", ""]
    return "\n".join(lines)
