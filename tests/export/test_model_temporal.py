"""Temporal FLAG: windows are causal and in the current frame's canonical frame, gaps are filled like the
library fills them, and a temporal model trains, resumes and decodes."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch
from flag_avatar import train
from flag_avatar.model import FlagModel, get_config
from flag_avatar.model.synthetic import synthetic_arrays, write_synthetic_dataset
from flag_avatar.model.temporal import (
    Window,
    clip_starts,
    fill_missing,
    receptive_dilations,
    simulate_tracking,
    to_current_frame,
    window_rows,
    yaw_matrix,
)


def test_windows_stay_inside_their_clip_and_pad_its_start() -> None:
    clip = torch.tensor([0, 0, 0, 1, 1, 1, 1])
    rows, valid = window_rows(torch.tensor([1, 4, 6]), clip_starts(clip), 3)
    assert rows.tolist() == [[0, 0, 1], [3, 3, 4], [4, 5, 6]]
    assert valid.tolist() == [[False, True, True], [False, True, True], [True, True, True]]


def test_current_frame_coordinates_agree_with_the_world() -> None:
    g = torch.Generator().manual_seed(0)
    yaw = torch.rand(1, 4, generator=g) * 6.0 - 3.0
    origin = torch.randn(1, 4, 3, generator=g) * torch.tensor([1.0, 0.0, 1.0])
    world = torch.randn(3, generator=g)
    world_rot = torch.linalg.qr(torch.randn(3, 3, generator=g))[0]
    # The same world point and rotation seen from four canonical frames.
    local = [(yaw_matrix(-yaw[0, s]) @ (world - origin[0, s]), yaw_matrix(-yaw[0, s]) @ world_rot)
             for s in range(4)]
    rows = torch.stack([torch.cat([r[:, 0], r[:, 1], p]) for p, r in local])
    obs = rows.reshape(1, 4, 1, 9).expand(1, 4, 3, 9)
    out = to_current_frame(obs.contiguous(), yaw, origin)
    for s in range(4):
        assert torch.allclose(out[0, s], out[0, 3], atol=1e-5)


def test_gaps_are_interpolated_and_the_unreceived_start_is_invalid() -> None:
    values = torch.arange(6, dtype=torch.float32).reshape(1, 6, 1) * 10.0
    received = torch.tensor([[False, True, False, False, True, True]])
    filled, valid = fill_missing(values, received)
    assert filled[0, :, 0].tolist() == pytest.approx([10.0, 10.0, 20.0, 30.0, 40.0, 50.0])
    assert valid[0].tolist() == [False, True, True, True, True, True]


def test_simulated_tracking_keeps_the_current_frame_and_fills_the_rest() -> None:
    cfg = get_config("temporal").temporal
    cfg.aug_rate_p, cfg.aug_drop_p, cfg.aug_cold_p = 1.0, 0.3, 0.5
    g = torch.Generator().manual_seed(3)
    b, t = 64, cfg.window
    obs = torch.randn(b, t, 3, 9, generator=g)
    w = simulate_tracking(Window(obs, torch.ones(b, t, 2), torch.ones(b, t)), cfg, g)
    assert torch.equal(w.obs[:, -1], obs[:, -1])
    assert torch.isfinite(w.obs).all()
    assert bool((w.valid[:, -1] == 1).all()) and bool((w.valid == 0).any())
    # Valid slots form a suffix: history, once it starts, is never missing.
    assert bool((w.valid[:, 1:] >= w.valid[:, :-1]).all())


def test_the_receptive_field_covers_the_window() -> None:
    for window, kernel in [(2, 3), (15, 3), (30, 3), (45, 3), (30, 2)]:
        field = 1 + sum((kernel - 1) * d for d in receptive_dilations(window, kernel))
        assert field >= window


def _model() -> FlagModel:
    torch.manual_seed(0)
    model = FlagModel(get_config("tiny-temporal")).eval()
    a = synthetic_arrays(64)
    rows, valid = window_rows(torch.arange(64), clip_starts(a["clip_id"].long()), model.window)
    obs = to_current_frame(a["obs"][rows], a["yaw"][rows], a["origin"][rows])
    window = Window(obs, torch.ones(64, model.window, 2), valid.float())
    feats = torch.cat([a["joint_rot6d"], a["joints"]], -1)
    model.fit_stats(a["pose"].reshape(-1, 66), a["obs"], a["betas"], feats, window)
    return model


def test_frame_t_does_not_see_later_frames() -> None:
    model = _model()
    a = synthetic_arrays(120, seed=5)
    starts = clip_starts(a["clip_id"].long())
    t = 30  # inside the first clip of 50 frames

    def pose_at(arrays: dict[str, torch.Tensor]) -> torch.Tensor:
        rows, valid = window_rows(torch.tensor([t]), starts, model.window)
        win = Window(to_current_frame(arrays["obs"][rows], arrays["yaw"][rows], arrays["origin"][rows]),
                     torch.ones(1, model.window, 2), valid.float())
        with torch.no_grad():
            temporal = model.encode_window(win)
            return model.generate(arrays["obs"][t : t + 1], arrays["betas"][t : t + 1], torch.ones(1, 2),
                                  temporal=temporal)

    before = pose_at(a)
    later = {k: v.clone() for k, v in a.items()}
    for k in ("obs", "yaw", "origin"):
        later[k][t + 1 :] = torch.randn_like(later[k][t + 1 :]) * 5.0
    assert torch.equal(pose_at(later), before)
    earlier = {k: v.clone() for k, v in a.items()}
    earlier["obs"][t - 2] += 0.5
    assert not torch.allclose(pose_at(earlier), before)


def test_window_one_is_the_per_frame_model() -> None:
    with pytest.raises(ValueError, match="train.w_speed=0"):
        get_config("temporal", ["temporal.window=1"])  # the shipped temporal set trains on pairs
    model = FlagModel(get_config("temporal", ["temporal.window=1", "train.w_speed=0", "train.w_foot_speed=0"]))
    assert model.temporal is None and model.window == 1
    shipped = FlagModel(get_config("shipped"))
    assert model.flow.context_encoder.net[0].in_features == shipped.flow.context_encoder.net[0].in_features
    with pytest.raises(ValueError, match="per-frame model"):
        model.encode_window(Window(torch.zeros(1, 2, 3, 9), torch.ones(1, 2, 2), torch.ones(1, 2)))


def test_a_temporal_model_asks_for_its_window() -> None:
    model = _model()
    obs, betas, vis = torch.zeros(2, 3, 9), torch.zeros(2, 10), torch.ones(2, 2)
    with pytest.raises(ValueError, match="temporal: this model reads a window of 6 frames"):
        model.generate(obs, betas, vis)
    with pytest.raises(ValueError, match=r"window.obs: expected shape \[B,6,3,9\]"):
        model.encode_window(Window(torch.zeros(2, 5, 3, 9), torch.ones(2, 5, 2), torch.ones(2, 5)))


def test_a_temporal_model_trains_and_resumes_exactly(tmp_path: Path) -> None:
    data = write_synthetic_dataset(tmp_path / "data", n_train=300, n_val=64, n_test=8)

    def run(out: Path, *extra: str) -> int:
        return train.main(["--config", "tiny-temporal", "--data", str(data), "--out", str(out),
                           "--fk", "simple", "--quiet", "--threads", "1", *extra])

    assert run(tmp_path / "a") == 0
    assert run(tmp_path / "b", "--stop-after", "35") == 0
    assert run(tmp_path / "b", "--resume") == 0
    a = FlagModel.load(tmp_path / "a" / "model.pt")
    b = FlagModel.load(tmp_path / "b" / "model.pt")
    assert a.window == 6
    for k, v in a.state_dict().items():
        assert torch.allclose(v, b.state_dict()[k], atol=1e-6), k
    assert math.isfinite(float(a.temporal.std.sum()))  # type: ignore[union-attr]


def test_pairs_are_a_frame_and_the_one_before_it_in_its_clip(tmp_path: Path) -> None:
    data = write_synthetic_dataset(tmp_path / "data", n_train=300, n_val=64, n_test=8)
    d = train.Data.load(data, 64, torch.device("cpu"), 0.0, window=6)
    b = d.batch(64, torch.Generator().manual_seed(0), pairs=True)
    assert b["pose"].shape[0] == 64
    now, before = slice(0, 32), slice(32, 64)
    # Frame t - 1's window is frame t's shifted by one slot (both clamped to the clip's first frame) ...
    assert torch.equal(b["win_obs"][before, 1:], b["win_obs"][now, :-1])
    # ... and its pose is the one in the slot before t.
    assert torch.equal(b["pose"][before], b["win_pose"][now, -2])
    assert not torch.equal(b["pose"][before], b["pose"][now])
    per_frame = train.Data.load(data, 64, torch.device("cpu"), 0.0, window=1)
    with pytest.raises(ValueError, match="pairs of consecutive frames need a temporal dataset"):
        per_frame.batch(8, torch.Generator(), pairs=True)


def test_error_speed_counts_only_an_error_that_changes() -> None:
    from flag_avatar.model.losses import error_speed

    g = torch.Generator().manual_seed(0)
    true = torch.randn(4, 22, 3, generator=g)
    offset = torch.randn(2, 22, 3, generator=g)
    # The same error at t and t - 1 (and any shift of the whole body) adds no jitter.
    held = true + torch.cat([offset, offset]) + torch.randn(4, 1, 3, generator=g)
    assert float(error_speed(held, true, 30.0)) < 1e-5
    moved = held.clone()
    moved[0, 4] += torch.tensor([0.01, 0.0, 0.0])  # one joint of the first pair's frame t, 1 cm
    assert math.isclose(float(error_speed(moved, true, 30.0)), 0.3 / (2 * 22), rel_tol=2e-3)
    # Of the feet alone: a knee's error moving is none of theirs, a toe's is (1 of 4 joints).
    from flag_avatar.data.contacts import FOOT_JOINTS

    assert float(error_speed(moved, true, 30.0, FOOT_JOINTS)) < 1e-5
    toe = held.clone()
    toe[0, 10] += torch.tensor([0.0, 0.0, 0.01])
    assert math.isclose(float(error_speed(toe, true, 30.0, FOOT_JOINTS)), 0.3 / (2 * 4), rel_tol=2e-3)


def test_the_error_speed_needs_a_temporal_model(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"train.w_speed: .*temporal.window > 1"):
        get_config("tiny", ["train.w_speed=1.0"])
    cfg = get_config("tiny-temporal", ["train.w_speed=1.0"])
    assert cfg.train.w_speed == 1.0
    data = write_synthetic_dataset(tmp_path / "data", n_train=300, n_val=64, n_test=8)
    out = tmp_path / "run"
    assert train.main(["--config", "tiny-temporal", "--set", "train.w_speed=1.0", "--data", str(data),
                       "--out", str(out), "--fk", "simple", "--quiet", "--threads", "1"]) == 0
    speeds = {(r["stage"], r["metric"]): float(r["value"]) for r in train.read_log(out / "log.csv")
              if r["metric"] in ("mode_speed", "lra_speed")}
    assert {("flow", "mode_speed"), ("lra", "lra_speed")} <= set(speeds)
    assert all(math.isfinite(v) and v > 0 for v in speeds.values())
    with pytest.raises(ValueError, match=r"train.w_foot_speed: .*train.w_speed > 0"):
        get_config("tiny-temporal", ["train.w_foot_speed=1.0"])
    # The feet's term trains from the same pairs, logged beside the whole body's.
    out = tmp_path / "feet"
    assert train.main(["--config", "tiny-temporal", "--set", "train.w_speed=1.0", "train.w_foot_speed=2.0",
                       "--data", str(data), "--out", str(out), "--fk", "simple", "--quiet", "--threads", "1"]) == 0
    metrics = {(r["stage"], r["metric"]) for r in train.read_log(out / "log.csv")}
    assert {("flow", "mode_foot_speed"), ("lra", "lra_foot_speed")} <= metrics
