"""Paired differences with a clip bootstrap interval, on cases with known answers."""

import numpy as np
import pytest
from flag_avatar.evaluate import paired


def _clips(sizes: list[int]) -> np.ndarray:
    return np.repeat(np.arange(len(sizes)), sizes)


def test_a_constant_offset_has_a_point_interval():
    clip_id = _clips([5, 9, 3, 7])
    a = np.linspace(1.0, 4.0, len(clip_id))
    c = paired.compare(a, a + 0.25, clip_id, replicates=200)
    assert c["difference"] == pytest.approx(-0.25)
    assert c["interval"] == pytest.approx([-0.25, -0.25])
    assert c["clips_a_lower"] == 1.0 and c["clips"] == 4


def test_the_interval_resamples_clips_not_frames():
    # Ten clips whose difference is constant within a clip, +1 or -1 alternately: the mean is 0, and
    # with clips as the unit the interval is wide. Frame resampling would give a far narrower one.
    rng = np.random.default_rng(1)
    clip_id = _clips([200] * 10)
    diff = np.repeat(np.tile([1.0, -1.0], 5), 200)
    low, high = paired.clip_bootstrap(diff, clip_id, replicates=2000, seed=0)
    assert low < -0.3 and high > 0.3 and low < 0 < high
    frames = rng.choice(diff, size=(2000, diff.size)).mean(axis=1)
    assert (high - low) > 5 * (np.percentile(frames, 97.5) - np.percentile(frames, 2.5))


def test_a_clear_difference_excludes_zero_and_the_interval_holds_the_mean():
    rng = np.random.default_rng(2)
    clip_id = _clips(list(rng.integers(20, 80, size=40)))
    per_clip = rng.normal(0.5, 0.3, size=40)
    diff = per_clip[clip_id] + rng.normal(0.0, 0.2, size=clip_id.size)
    b = rng.uniform(3.0, 6.0, size=clip_id.size)
    c = paired.compare(b + diff, b, clip_id, seed=3)
    low, high = c["interval"]
    assert 0 < low < c["difference"] < high
    assert c["a"] - c["b"] == pytest.approx(c["difference"])
    # Frame-weighted: a long clip counts for its frames, as the main table's means do.
    assert c["difference"] == pytest.approx(diff.mean())


def test_the_same_seed_gives_the_same_interval():
    rng = np.random.default_rng(4)
    clip_id = _clips([30] * 12)
    diff = rng.normal(size=clip_id.size)
    assert paired.clip_bootstrap(diff, clip_id, seed=7) == paired.clip_bootstrap(diff, clip_id, seed=7)
    assert paired.clip_bootstrap(diff, clip_id, seed=7) != paired.clip_bootstrap(diff, clip_id, seed=8)


@pytest.mark.parametrize(
    ("diff", "clip_id", "kwargs", "message"),
    [
        (np.zeros(3), np.zeros(4), {}, "same length"),
        (np.zeros(0), np.zeros(0), {}, "no frames"),
        (np.array([0.0, np.nan]), np.zeros(2), {}, "non-finite"),
        (np.zeros(2), np.zeros(2), {"replicates": 0}, "replicates"),
        (np.zeros(2), np.zeros(2), {"level": 1.0}, "level"),
    ],
)
def test_bad_input_is_refused_by_name(diff, clip_id, kwargs, message):
    with pytest.raises(ValueError, match=message):
        paired.clip_bootstrap(diff, clip_id, **kwargs)


def test_only_pairs_with_both_methods_are_compared():
    clip_id = _clips([4, 4])
    err = {"mpjpe_full_cm": np.arange(8.0), "mpjpe_upper_cm": np.ones(8)}
    block = paired.paired_analysis({"flag_mu": err, "mlp_regressor": err}, clip_id, replicates=50)
    assert list(block["pairs"]) == ["flag_mu - mlp_regressor"]
    pair = block["pairs"]["flag_mu - mlp_regressor"]
    assert pair["a"] == "flag_mu" and set(pair) == {"a", "b", "mpjpe_full_cm", "mpjpe_upper_cm"}
    assert pair["mpjpe_full_cm"]["difference"] == 0.0
    assert block["resampled"] == "clips" and block["replicates"] == 50
