"""The discussion's comparative words follow the measured numbers, and JSON output is strict."""

import json
import math
from pathlib import Path

from flag_avatar.evaluate import report


def _row(upper, full, hands=5.0):
    return {
        "mpjpe_upper_cm": upper,
        "mpjpe_full_cm": full,
        "mpjpe_lower_cm": full + 1,
        "hand_error_cm": hands,
        "jitter": 3.0,
    }


def _results(flag_upper, flag_full, reg_upper, reg_full, ablation_full):
    return {
        "methods": {
            "flag_mu": _row(flag_upper, flag_full),
            "flag_zero": _row(flag_upper + 1, flag_full + 1),
            "mlp_regressor": _row(reg_upper, reg_full),
            "analytic_ik": _row(5.0, 7.0, hands=0.2),
            "flag_no_intermediate_supervision": _row(flag_upper, ablation_full),
            "nearest_neighbour": {"missing": "why"},
        },
        "ground_truth": {"jitter": 2.0},
        "calibration": {
            "spearman_joint_spread_vs_error": 0.5,
            "samples": 4,
            "mpjpe_full_mu_cm": 6.0,
            "mpjpe_full_best_of_4_cm": 5.0,
        },
    }


def test_words_follow_the_numbers():
    text = "\n".join(report.discussion(_results(1.0, 4.0, 2.0, 5.0, 4.5)))
    assert "better on the upper body" in text and "better on the full body" in text
    assert "FLAG beats the MLP regressor" in text
    assert "0.50 cm worse than the shipped model (with it)" in text and "in line with the paper" in text
    assert "z = mu_H is 1.00 cm better than z = 0" in text
    text = "\n".join(report.discussion(_results(6.0, 6.4, 4.3, 5.4, 6.3)))
    assert "worse on the upper body" in text and "worse on the full body" in text
    assert "FLAG does not beat the MLP regressor" in text
    assert "does not show up here" in text
    # Shipped without it, the ablation is the model with it: the same words follow the same numbers.
    r = _results(1.0, 4.0, 2.0, 5.0, 4.5)
    r["methods"]["flag_intermediate_supervision"] = r["methods"].pop("flag_no_intermediate_supervision")
    text = "\n".join(report.discussion(r))
    assert (
        "With it FLAG scores 4.50 cm full" in text
        and "0.50 cm worse than the shipped model (without it)" in text
    )
    assert "does not show up here" in text


def test_the_paired_sentence_follows_the_interval():
    for interval, words in (
        ([-0.2, -0.1], "lies below zero: FLAG is ahead"),
        ([0.1, 0.2], "lies above zero: the regressor is ahead"),
        ([-0.1, 0.1], "spans zero: these clips do not tell the two apart"),
    ):
        r = _results(1.0, 4.0, 2.0, 5.0, 4.5)
        c = {"difference": sum(interval) / 2, "interval": interval}
        r["paired"] = {"level": 0.95, "pairs": {"flag_mu - mlp_regressor": {
            "mpjpe_full_cm": c, "mpjpe_upper_cm": c}}}
        text = "\n".join(report.discussion(r))
        assert f"{c['difference']:+.3f} [{interval[0]:+.3f}, {interval[1]:+.3f}] cm full body" in text
        assert words in text
    # Results written before the paired analysis existed still make a discussion.
    assert "Paired" not in "\n".join(report.discussion(_results(1.0, 4.0, 2.0, 5.0, 4.5)))


def test_json_has_no_nan_and_no_numpy(tmp_path):
    import numpy as np

    path = tmp_path / "r.json"
    report.write_json(path, {"a": float("nan"), "b": [np.float32(1.5), math.inf], "c": {"d": np.int64(3)}})
    assert json.loads(path.read_text()) == {"a": None, "b": [1.5, None], "c": {"d": 3}}
    assert not list(tmp_path.glob(".*tmp"))


def test_the_prior_only_sentence_follows_the_curve():
    def text(mpjpe, logdet):
        r = _results(1.0, 4.0, 2.0, 5.0, 4.5)
        flat = {"mpjpe_full_cm": [5.0, 5.0]}
        r["optimisation"] = {"curves": {
            "latent_from_zero": flat, "latent_from_mu": flat, "pose_from_mu": flat,
            "pose_from_mu_prior_only": {"mpjpe_full_cm": mpjpe, "logdet": logdet, "latent_norm": [1.0, 3.0]},
        }}
        return "\n".join(report.discussion(r))

    drifts = text([5.0, 5.8], [150.0, 165.0])
    assert "from 5.00 to 5.80 cm while log|det| of the flow rises by 15.0 nats" in drifts
    assert "is not the decoded pose: the Jacobian term of Eq. 9" in drifts
    moved = text([5.0, 5.8], [150.0, 149.0])
    assert "is not the decoded pose" in moved and "Jacobian" not in moved
    assert "stays near the decoded pose" in text([5.0, 5.02], [150.0, 165.0])


def test_the_device_section_says_what_the_calibration_missed():
    row = {**_row(4.0, 5.0), "hand_error_true_cm": 3.0}
    sc = {"hands_tracked_share": [1.0, 1.0], "methods": {"flag_temporal_mu": row}}
    dev = {"seed": 0, "frames": 10, "standing_eye_rise": 0.0313,
           "scenarios": {"ideal": {**sc, "height_error_cm": None},
                         "controllers": {**sc, "height_error_cm": -1.39, "height_error_abs_cm": 2.18}}}
    text = "\n".join(report._device_section({"device": dev}, {}, Path("results.md")))
    assert "standing eye rise of +3.13 cm misses the true height by 2.18 cm on average (-1.39 cm signed)" in text
    del dev["scenarios"]["controllers"]
    assert "misses the true height" not in "\n".join(report._device_section({"device": dev}, {}, Path("results.md")))
