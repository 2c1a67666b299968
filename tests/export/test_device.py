"""Device-realistic observations (flag_avatar.device): the generator's geometry against the library's
conventions, its randomness, the hand-tracking field of view, the height calibration, and the evaluation's
device section on a small split of the shipped body."""

from dataclasses import replace

import numpy as np
import pytest
import torch
from flag_avatar.body.model import BodyModel
from flag_avatar.body.skeleton import HEAD
from flag_avatar.data.split import open_split
from flag_avatar.device.calibration import (
    betas_for_height,
    height_for_viewer,
    height_mapping,
)
from flag_avatar.device.eyes import eye_offsets
from flag_avatar.device.generator import CONTROLLERS, HAND_TRACKING, IDEAL, device_split
from flag_avatar.device.xr import (
    STANDING_EYE_RISE,
    VIEWER_REFERENCE_HEIGHT,
    VIEWER_TO_HEAD,
    WEBXR_ROTATIONS,
    viewer_to_head,
)
from flag_avatar.evaluate.synthetic import make_split
from flag_avatar.paths import ROOT

BODY = ROOT / "public" / "models" / "body.bin"
EXACT = replace(CONTROLLERS, body="true", hold_cm=0.0, hold_deg=0.0, head_noise_mm=0.0, hand_noise_mm=0.0,
                noise_deg=0.0, rate_hz=0.0)


@pytest.fixture(scope="module")
def body():
    return BodyModel.load(BODY)


@pytest.fixture(scope="module")
def split(body, tmp_path_factory):
    path = tmp_path_factory.mktemp("device") / "val.npz"
    np.savez(path, **make_split(body, 4, 90, seed=3))
    # The synthetic frames keep the head's yaw: put them in the canonical frame the library derives.
    return device_split(open_split(path.parent, "val"), body, IDEAL).split


def test_the_default_viewer_offset_is_the_shipped_bodys_eyes(body):
    eyes = eye_offsets(body, torch.zeros(1, 10))[0].numpy()
    # In viewer coordinates: the head joint below and behind the eyes.
    np.testing.assert_allclose(WEBXR_ROTATIONS["head"] @ -eyes, VIEWER_TO_HEAD, atol=1e-4)
    h0, _ = height_mapping(body)
    assert abs(h0 - VIEWER_REFERENCE_HEIGHT) < 1e-4
    # Scaled with the height, it stays within 5 mm of the eyes of bodies from 1.49 to 1.90 m.
    for b0 in (-2.0, -1.0, 1.0, 2.0):
        betas = torch.zeros(1, 10)
        betas[0, 0] = b0
        h = h0 + height_mapping(body)[1][0] * b0
        e = eye_offsets(body, betas)[0].numpy()
        assert np.abs(WEBXR_ROTATIONS["head"] @ -e - viewer_to_head(h)).max() < 0.005


def test_the_ideal_scenario_is_the_split_itself(body, split):
    d = device_split(split, body, IDEAL)
    torch.testing.assert_close(d.split.obs, split.obs, atol=1e-6, rtol=0)
    torch.testing.assert_close(d.split.joints, split.joints, atol=1e-6, rtol=0)
    assert bool((d.visible == 1).all())


def test_grips_through_the_library_give_back_the_wrists_and_the_offset_the_head(body, split):
    d = device_split(split, body, EXACT)
    world = split.to_world(split.obs[:, :, 6:9])
    got = d.split.to_world(d.split.obs[:, :, 6:9])
    # The grip table's inverse, then the library's grip offset: the wrist joints exactly.
    torch.testing.assert_close(got[:, 1:], world[:, 1:], atol=1e-5, rtol=0)
    torch.testing.assert_close(d.split.obs[:, 1:, :6], split.obs[:, 1:, :6], atol=1e-5, rtol=0)
    # The viewer at the eyes, the default offset back to the head joint: within the error of scaling one
    # offset by the height (these bodies vary all ten betas).
    assert float((got[:, 0] - world[:, 0]).norm(dim=-1).max()) < 0.01
    bare = device_split(split, body, replace(EXACT, offset="none"))
    off = bare.split.to_world(bare.split.obs[:, :, 6:9])[:, 0] - world[:, 0]
    assert 0.08 < float(off.norm(dim=-1).mean()) < 0.10  # the eyes are 9 cm from the head joint
    # The ground truth is in the derived head's canonical frame: re-placing it at that head changes nothing.
    torch.testing.assert_close(d.split.joints[:, HEAD], d.split.obs[:, 0, 6:9], atol=0.01, rtol=0)


def test_the_same_seed_draws_the_same_devices(body, split):
    a, b = device_split(split, body, CONTROLLERS, 5), device_split(split, body, CONTROLLERS, 5)
    c = device_split(split, body, CONTROLLERS, 6)
    assert torch.equal(a.split.obs, b.split.obs)
    assert not torch.equal(a.split.obs, c.split.obs)
    # Hold errors of a few centimetres, noise of millimetres.
    err = (a.split.obs[:, 1:, 6:9] - a.true_wrists).norm(dim=-1)
    assert 0.005 < float(err.mean()) < 0.06


def test_hand_tracking_loses_a_hand_out_of_the_cameras_view(body, split):
    share = float(device_split(split, body, HAND_TRACKING).visible.mean())
    assert 0.0 < share < 1.0  # the synthetic arms hang low: in view some of the time
    assert float(device_split(split, body, replace(HAND_TRACKING, fov_deg=(179.0, 179.0))).visible.mean()) > share
    assert bool((device_split(split, body, replace(HAND_TRACKING, fov_deg=(1.0, 1.0))).visible == 0).all())


def test_height_calibration_finds_the_height_whose_eyes_are_at_the_viewer(body):
    h0, coef = height_mapping(body)
    for h in (1.55, 1.7, 1.85):
        betas = torch.as_tensor(betas_for_height(body, h), dtype=torch.float32)[None]
        assert abs(h0 + float(coef @ betas[0].double().numpy()) - h) < 1e-6
        eyes = float(body.rest_joints(betas)[0, HEAD, 1]) - viewer_to_head(h)[1]
        assert abs(height_for_viewer(body, eyes, rise=0.0) - h) < 1e-4
        # Standing straight, the eyes are STANDING_EYE_RISE (scaled with the height) above the rest pose's.
        assert abs(height_for_viewer(body, eyes + STANDING_EYE_RISE * h / VIEWER_REFERENCE_HEIGHT) - h) < 1e-4
        assert height_for_viewer(body, eyes) < h - 0.02
    lo = height_for_viewer(body, 0.5)
    assert abs(lo - (h0 - 3 * abs(coef[0]))) < 1e-9  # clamped to the range the betas reach


def test_the_standing_eye_rise_is_what_the_standing_frames_read(body, split):
    from flag_avatar.device.generator import standing_eye_rise

    out = standing_eye_rise(split, body)
    assert out["clips"] == len(np.unique(split.clip_id)) and set(out["by_source"]) == {
        split.source_name(int(s)) for s in np.unique(split.source)}
    # Bodies that stand 4 cm taller over the same floor read 4 cm more (at the reference height).
    up = torch.tensor([0.0, 0.04, 0.0])
    obs = split.obs.clone()
    obs[..., 6:9] += up
    taller = standing_eye_rise(replace(split, joints=split.joints + up, obs=obs), body)
    assert taller["median"] - out["median"] == pytest.approx(0.04 * VIEWER_REFERENCE_HEIGHT / 1.7, abs=0.006)


def test_calibrated_bodies_come_from_the_viewer_height(body, split):
    d = device_split(split, body, replace(EXACT, body="calibrated", offset="none"))
    viewer_y = (d.split.obs[:, 0, 7] + d.split.origin[:, 1] - split.origin[:, 1]).numpy()  # the bare viewer
    for c in np.unique(split.clip_id):
        rows = np.flatnonzero(split.clip_id == c)
        expected = height_for_viewer(body, float(np.percentile(viewer_y[rows], 90)))
        np.testing.assert_allclose(d.height[rows], expected, atol=1e-6)
        np.testing.assert_allclose(d.split.betas[rows].numpy(), np.tile(betas_for_height(body, expected), (len(rows), 1)),
                                   atol=1e-6)


def test_a_height_and_an_arm_span_give_the_likeliest_body_that_has_them(body):
    from flag_avatar.device.calibration import arm_spans, betas_for_height_and_span, heights_of

    span0 = float(arm_spans(body, np.zeros(10))[0])
    assert 1.2 < span0 < 1.45  # a T-pose's wrists, for a 1.70 m body
    h0, _ = height_mapping(body)
    # The mean body's own measurements give the mean body back.
    np.testing.assert_allclose(betas_for_height_and_span(body, h0, span0), np.zeros(10), atol=1e-5)
    for h, a in ((1.6, 1.30), (1.8, 1.38), (1.75, 1.45)):
        b = betas_for_height_and_span(body, h, a, 1e-4, 1e-4)  # near exact measurements
        assert abs(heights_of(body, b[None])[0] - h) < 1e-3 and abs(arm_spans(body, b)[0] - a) < 1e-3
    # With errors the solve trades the two: the less certain measurement gives way.
    trust_span = betas_for_height_and_span(body, 1.7, 1.45, 0.05, 0.005)
    trust_height = betas_for_height_and_span(body, 1.7, 1.45, 0.005, 0.05)
    assert heights_of(body, trust_span[None])[0] > heights_of(body, trust_height[None])[0] + 0.01
    assert abs(arm_spans(body, trust_span)[0] - 1.45) < 0.01
    assert np.abs(betas_for_height_and_span(body, 2.5, 2.8)).max() <= 3.0


def test_the_arm_span_calibration_reads_the_true_arms_and_changes_nothing_else(body, split):
    from flag_avatar.device.calibration import arm_spans, heights_of
    from flag_avatar.device.generator import calibration_errors

    plain = device_split(split, body, CONTROLLERS, seed=4)
    spans = device_split(split, body, replace(CONTROLLERS, arm_span=True), seed=4)
    # The same devices (the T-pose draws its own randomness), another body: only the head moves, by what the
    # viewer offset scales with the calibrated height.
    torch.testing.assert_close(spans.split.obs[..., :6], plain.split.obs[..., :6])
    moved = (spans.split.obs[..., 6:] - plain.split.obs[..., 6:]).norm(dim=-1)
    assert 0 < float(moved.max()) < 0.003
    assert np.isnan(plain.arm_span).all()
    first = np.unique(np.asarray(split.clip_id), return_index=True)[1]
    true_span = arm_spans(body, split.betas.numpy()[first])
    miss = spans.arm_span[first] - true_span
    assert np.abs(miss).max() < 0.1 and abs(np.median(miss)) < 0.04  # holds, noise, arms a little off
    np.testing.assert_allclose(spans.height, heights_of(body, spans.split.betas.double().numpy()), atol=1e-5)
    # Held exactly, straight arms read the rest span.
    exact = replace(CONTROLLERS, arm_span=True, hold_cm=0.0, hold_deg=0.0, hand_noise_mm=0.0, tpose_deg=0.0)
    np.testing.assert_allclose(device_split(split, body, exact).arm_span[first], true_span, atol=1e-5)
    with pytest.raises(ValueError, match="controllers"):
        device_split(split, body, replace(HAND_TRACKING, arm_span=True))
    errors = calibration_errors(split, body)
    assert errors["clips"] == len(first) and errors["arm_span"]["sigma"] >= 0 and errors["height"]["rms"] >= 0


def test_the_stored_golden_vectors_are_current(body):
    import json

    from flag_avatar.device.fixtures import device_vectors
    from flag_avatar.fixtures import FIXTURES

    stored = json.loads((FIXTURES / "device.json").read_text())
    fresh = json.loads(json.dumps(device_vectors(body)))
    assert stored.keys() == fresh.keys()
    for key in ("viewer_to_head", "reference_height", "bodies", "grips", "calibration"):
        np.testing.assert_allclose(np.asarray(_flat(stored[key])), np.asarray(_flat(fresh[key])), atol=1e-9,
                                   err_msg=key)


def _flat(x):
    if isinstance(x, dict):
        return [v for k in sorted(x) for v in _flat(x[k])]
    if isinstance(x, list):
        return [v for item in x for v in _flat(item)]
    return [] if x is None else [float(x)]


def test_the_device_section_scores_the_shipped_sets_on_each_scenario(body, split):
    from flag_avatar.baselines import temporal as temporal_store
    from flag_avatar.evaluate import methods, temporal
    from flag_avatar.evaluate.device import SCENARIOS, device_section
    from flag_avatar.hands.latent_fit import LatentFitConfig
    from flag_avatar.model.flag import FlagModel as TemporalFlag
    from flag_avatar.model.surface import load_flag

    weights = ROOT / "export" / "weights"
    model, flag = load_flag(weights / "flag.pt"), TemporalFlag.load(weights / "flag-temporal.pt")
    regressor = temporal_store.load(weights / "temporal-regressor.pt")[0]
    indices = np.arange(len(split))[::3]
    out = device_section(body, model, flag, regressor, split, indices, indices[::2], LatentFitConfig(iterations=2),
                         seed=0, log=lambda _: None)
    assert list(out["scenarios"]) == [s.name for s in SCENARIOS]
    # What the calibration missed of the true height, where there is one.
    assert out["scenarios"]["ideal"]["height_error_cm"] is None
    miss = out["scenarios"]["controllers"]["height_error_cm"]
    assert abs(miss) <= out["scenarios"]["controllers"]["height_error_abs_cm"] < 30
    for sc in out["scenarios"].values():
        assert set(sc["methods"]) == {"flag_temporal_mu", "library_stream", "temporal_regressor"}
    # The ideal scenario is the evaluation's own protocol: the same figure as scoring the predictions directly.
    sub = split.take(indices)
    direct = methods.score(body, sub, temporal.predict_flag_temporal(flag, split, sub, indices).pose)
    ideal = out["scenarios"]["ideal"]["methods"]["flag_temporal_mu"]
    assert ideal["mpjpe_full_cm"] == pytest.approx(direct["mpjpe_full_cm"], abs=1e-5)
    assert ideal["hand_error_true_cm"] == pytest.approx(direct["hand_error_cm"], abs=1e-4)
    # The library's IK puts the hands on the controllers it was given; hold errors keep them off the truth.
    lib = out["scenarios"]["controllers"]["methods"]["library_stream"]
    assert lib["hand_error_cm"] < 1.0 < lib["hand_error_true_cm"]
    assert set(out["sweep"]["noise_mm"]) == {"0", "2", "5", "10"} and set(out["sweep"]["hold_cm"]) == {"0", "2", "5"}
    noise = [r["jitter"] for r in out["sweep"]["noise_mm"].values()]
    assert noise == sorted(noise)  # more noise, more jitter


def test_the_calibration_reads_the_standing_frames_not_a_crouch_or_a_jump():
    from flag_avatar.device.generator import standing_viewer_heights

    # One clip: 3 s crouched (feet down), 2 s standing at 1.60 m, a jump to 1.9 m (feet up), standing again.
    y = np.concatenate([np.full(90, 1.1), np.full(60, 1.6), np.full(15, 1.9), np.full(60, 1.6)])
    y = y + np.random.default_rng(0).normal(scale=0.002, size=len(y))
    down = np.ones((len(y), 4), bool)
    down[150:165] = False
    clip, frame = np.zeros(len(y), int), np.arange(len(y))
    assert standing_viewer_heights(y, clip, frame, down, 10.0)[0] == pytest.approx(1.6, abs=0.005)
    # Without contacts (or too few standing frames): the 90th percentile of the first seconds.
    assert standing_viewer_heights(y, clip, frame, None, 10.0)[0] == pytest.approx(np.percentile(y, 90))


def test_select_scores_the_temporal_candidates_on_device_scenarios(body, split, tmp_path, capsys):
    from flag_avatar.evaluate import select

    # The fixture's frames, in the canonical frame they were put in.
    arrays = make_split(body, 4, 90, seed=3)
    arrays.update({k: getattr(split, k).numpy() for k in ("pose", "trans", "obs", "joints", "yaw", "origin")})
    np.savez(tmp_path / "val.npz", **arrays)
    weights = ROOT / "export" / "weights"
    common = ["--data", str(tmp_path), "--body", str(BODY), "--max-frames", "120", "--window", "30"]
    rc = select.main(["--flag", str(weights / "flag-temporal.pt"), "--temporal-regressor",
                      str(weights / "temporal-regressor.pt"), "--device", "ideal", "controllers", *common])
    assert rc == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("| ") and "---" not in ln][1:]
    rows = {ln.split(" | ")[1]: [float(v) for v in ln.strip(" |").split(" | ")[2:7]] for ln in lines}
    assert list(rows) == ["temporal regressor", "z = mu_H", "z = 0", "temporal regressor, ideal",
                          "z = mu_H, ideal", "temporal regressor, controllers", "z = mu_H, controllers"]
    # The ideal scenario is the split itself; the controllers are not.
    for name in ("temporal regressor", "z = mu_H"):
        assert rows[f"{name}, ideal"] == pytest.approx(rows[name], abs=2e-3)
        assert rows[f"{name}, controllers"][0] != pytest.approx(rows[name][0], abs=1e-2)
    with pytest.raises(SystemExit, match="expected one of ideal, controllers"):
        select.main(["--flag", str(weights / "flag-temporal.pt"), "--device", "quest", *common])
