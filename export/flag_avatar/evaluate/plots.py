"""The figures of the results page, one function each (matplotlib, written atomically)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from flag_avatar.body.skeleton import JOINT_NAMES, PARENTS
from flag_avatar.evaluate.methods import METHOD_ORDER

PLOTS = ("optimisation", "calibration", "nll", "per_joint")


def plot_paths(img_dir: Path) -> dict[str, Path]:
    """Where `plots` writes each figure."""
    return {**{k: img_dir / f"results_{k}.png" for k in PLOTS}, "feet": img_dir / "feet-planted.png",
            "device": img_dir / "results_device.png"}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save_fig(fig: Any, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    tmp.replace(path)



def optimisation_plot(results: dict, path: Path) -> None:
    """MPJPE against fitting iterations, full and upper body."""
    plt = _pyplot()
    curves = results["optimisation"]["curves"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, key, title in zip(
        axes, ("mpjpe_full_cm", "mpjpe_upper_cm"), ("full body", "upper body"), strict=True
    ):
        for name, c in curves.items():
            ax.plot(
                range(len(c[key])),
                c[key],
                label=name.replace("_", " "),
                linestyle=(":" if "no_prior" in name or "prior_only" in name
                           else "-" if name.startswith("latent") else "--"),
            )
        ax.set_xlabel("L-BFGS iteration")
        ax.set_ylabel("MPJPE (cm, root-relative)")
        ax.set_title(f"Fitting with the FLAG prior: {title}")
        ax.grid(alpha=0.3)
    axes[0].legend()
    _save_fig(fig, path)
    plt.close(fig)


def calibration_plot(results: dict, path: Path) -> None:
    """Actual joint error against predicted spread, per spread decile."""
    plt = _pyplot()
    bins = results["calibration"]["bins"]
    fig, ax = plt.subplots(figsize=(4.8, 4.2))
    s = [b["spread_cm"] for b in bins]
    e = [b["error_cm"] for b in bins]
    ax.plot(s, e, "o-", label="z = mu_H error per spread decile")
    top = max([*s, *e, 1e-3])
    ax.plot([0, top], [0, top], ":", color="grey", label="error = spread")
    ax.set_xlabel("predicted spread of a joint (cm)")
    ax.set_ylabel("actual joint error (cm)")
    ax.set_title("Calibration of Sigma_H")
    ax.legend()
    ax.grid(alpha=0.3)
    _save_fig(fig, path)
    plt.close(fig)


def nll_plot(raw: dict, path: Path) -> None:
    """Histograms of the NLL of true, manipulated and noise poses."""
    plt = _pyplot()
    nll = raw["nll"]
    fig, ax = plt.subplots(figsize=(6.4, 3.8))

    def squash(v: np.ndarray) -> np.ndarray:
        # NLLs span from about -100 to 1e9 here: a signed log keeps every category readable.
        return np.sign(v) * np.log10(1.0 + np.abs(v))

    finite = np.concatenate([squash(v[np.isfinite(v)]) for v in nll.values()])
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    hi = max(hi, lo + 1e-3)
    for name, v in nll.items():
        ax.hist(squash(v[np.isfinite(v)]), bins=80, range=(lo, hi), alpha=0.5, label=name.replace("_", " "))
    ax.set_xlabel("negative log-likelihood under the flow, sign(NLL) * log10(1 + |NLL|)")
    ax.set_ylabel("frames")
    ax.legend()
    _save_fig(fig, path)
    plt.close(fig)


def per_joint_plot(results: dict, path: Path) -> None:
    """Per-joint root-relative error of every method."""
    plt = _pyplot()
    present = [m for m in METHOD_ORDER if "per_joint_cm" in results["methods"].get(m, {})]
    fig, ax = plt.subplots(figsize=(12, 4))
    width = 0.8 / max(len(present), 1)
    x = np.arange(len(JOINT_NAMES))
    for i, m in enumerate(present):
        ax.bar(x + i * width - 0.4 + width / 2, results["methods"][m]["per_joint_cm"], width, label=m)
    ax.set_xticks(x, JOINT_NAMES, rotation=60, ha="right")
    ax.set_ylabel("error (cm, root-relative)")
    ax.legend(ncol=4, fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    _save_fig(fig, path)
    plt.close(fig)


def feet_plot(strip: dict, path: Path) -> None:
    """A walking window for the ground truth, the free body and the planted one, side by side: each body at
    a few moments seen from the side along the walk (floor at 0), and below it the traces of its ankles
    and toes on the floor seen from above, dotted where the foot is down (the true contacts for the ground
    truth, the feet the planter held for the planted body)."""
    plt = _pyplot()
    bodies: dict[str, np.ndarray] = strip["bodies"]
    first = next(iter(bodies.values()))
    # The walk's direction: the true pelvis's horizontal travel over the window (x if it stands still).
    travel = first[-1, 0, [0, 2]] - first[0, 0, [0, 2]]
    ahead = travel / n if (n := float(np.linalg.norm(travel))) > 1e-6 else np.array([1.0, 0.0])
    side = np.array([-ahead[1], ahead[0]])
    origin = first[0, 0, [0, 2]]
    moments = np.linspace(0, len(first) - 1, 6).round().astype(int)
    fig, axes = plt.subplots(2, len(bodies), figsize=(5.2 * len(bodies), 4.6), sharex=True,
                             gridspec_kw={"height_ratios": [1.7, 0.9]}, squeeze=False)
    colours = {7: "tab:blue", 10: "tab:blue", 8: "tab:red", 11: "tab:red"}
    for k, (name, joints) in enumerate(bodies.items()):
        ax, top = axes[0, k], axes[1, k]
        along = (joints[..., [0, 2]] - origin) @ ahead
        across = (joints[..., [0, 2]] - origin) @ side
        height = joints[..., 1] - strip["floor"]
        down = strip["held"] if "planted" in name else strip["true_contacts"] if k == 0 else None
        for t in moments:
            for j, p in enumerate(PARENTS):
                if p >= 0:
                    ax.plot(along[t, [p, j]], height[t, [p, j]], color="0.35", lw=1.2)
        for j, c in colours.items():
            ax.plot(along[:, j], height[:, j], color=c, lw=0.8, alpha=0.6)
            top.plot(along[:, j], across[:, j], color=c, lw=0.8, alpha=0.5)
            if down is not None:
                held = down[:, 0 if j in (7, 10) else 1]
                top.plot(along[held, j], across[held, j], ".", color=c, ms=3)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_title(name, fontsize=10)
        ax.set_aspect("equal")
        top.set_ylim(-0.4, 0.4)  # across the walk, stretched: a foot sliding sideways shows
        top.set_xlabel("along the walk (m)")
        top.grid(alpha=0.3)
    axes[0, 0].set_ylabel("height above the floor (m)")
    axes[1, 0].set_ylabel("across (m), from above")
    fig.suptitle(f"{strip['clip']}, {len(first) / 30:.1f} s from frame {strip['first_frame']}: left foot "
                 "blue, right red; dots: foot down", fontsize=9)
    _save_fig(fig, path)
    plt.close(fig)


def device_plot(sweep: dict, path: Path) -> None:
    """Full-body MPJPE and true hand error against the tracking noise and the controllers' hold error."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(8.4, 3.4), sharey=True)
    for ax, key, label in ((axes[0], "noise_mm", "tracking noise (mm, per axis)"),
                           (axes[1], "hold_cm", "controller hold error (cm, per axis)")):
        xs = [float(k) for k in sweep[key]]
        for col, name in (("mpjpe_full_cm", "full-body MPJPE"),
                          ("hand_error_true_cm", "hand error (true wrist)")):
            ax.plot(xs, [r[col] for r in sweep[key].values()], "o-", label=name)
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("cm")
    axes[0].legend()
    fig.suptitle(f"{sweep['method']} on the controllers scenario, one perturbation varied")
    _save_fig(fig, path)
    plt.close(fig)


def plots(results: dict, raw: dict, img_dir: Path) -> dict[str, Path]:
    out = plot_paths(img_dir)
    optimisation_plot(results, out["optimisation"])
    calibration_plot(results, out["calibration"])
    nll_plot(raw, out["nll"])
    per_joint_plot(results, out["per_joint"])
    if raw.get("feet") is not None:
        feet_plot(raw["feet"], out["feet"])
    else:
        del out["feet"]
    sweep = (results.get("device") or {}).get("sweep")
    if sweep:
        device_plot(sweep, out["device"])
    else:
        del out["device"]
    return out
