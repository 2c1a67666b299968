"""Device-realistic training augmentation (train/device_augmentation.py)."""

from dataclasses import replace

import numpy as np
import pytest
import torch
from flag_avatar.body.model import BodyModel
from flag_avatar.device.calibration import height_mapping
from flag_avatar.evaluate.synthetic import make_split
from flag_avatar.model.config import TrainConfig
from flag_avatar.paths import ROOT
from flag_avatar.train.device_augmentation import DeviceAugment


@pytest.fixture(scope="module")
def body():
    return BodyModel.load(ROOT / "public" / "models" / "body.bin")


@pytest.fixture(scope="module")
def batch(body):
    s = make_split(body, 2, 16, seed=1)
    b = {k: torch.from_numpy(s[k]) for k in ("obs", "betas", "pose", "joints")}
    b["win_obs"] = b["obs"][:, None].repeat(1, 4, 1, 1)  # four slots of the same frame
    return b


def test_without_perturbation_only_the_condition_betas_change(body, batch):
    aug = DeviceAugment(body, replace(TrainConfig(), aug_device_p=1.0, aug_device_scale=0.0))
    rows = torch.arange(0, 32, 2)
    out = aug(batch, torch.Generator().manual_seed(0), rows)
    torch.testing.assert_close(out["obs"], batch["obs"], atol=1e-6, rtol=0)
    torch.testing.assert_close(out["win_obs"], batch["win_obs"], atol=1e-6, rtol=0)
    h0, coef = height_mapping(body)
    true_h = h0 + batch["betas"].double().numpy() @ coef
    cond = out["cond_betas"].double().numpy()
    np.testing.assert_allclose((h0 + cond @ coef)[rows], true_h[rows], atol=1e-5)  # the height is kept ...
    assert np.all(cond[rows][:, 1:] == 0)  # ... the shape beyond it is unknown
    odd = torch.arange(1, 32, 2)
    torch.testing.assert_close(out["cond_betas"][odd], batch["betas"][odd])  # rows not chosen keep theirs


def test_hold_errors_move_the_wrists_centimetres_the_head_millimetres(body, batch):
    aug = DeviceAugment(body, replace(TrainConfig(), aug_device_p=1.0))
    out = aug(batch, torch.Generator().manual_seed(0), torch.arange(32))
    move = (out["obs"][..., 6:9] - batch["obs"][..., 6:9]).norm(dim=-1)
    assert 0.001 < float(move[:, 0].mean()) < 0.01
    assert 0.01 < float(move[:, 1:].mean()) < 0.06
    # One hold per sequence: every slot of a window moves its wrists alike, up to the tracking noise.
    slots = out["win_obs"][..., 1:, 6:9] - batch["win_obs"][..., 1:, 6:9]
    spread = (slots - slots.mean(1, keepdim=True)).norm(dim=-1)
    assert float(spread.max()) < 0.015 < float(slots.norm(dim=-1).mean()) + 0.01
    again = aug(batch, torch.Generator().manual_seed(0), torch.arange(32))
    assert torch.equal(again["obs"], out["obs"])  # the step's generator decides everything


def test_the_hold_and_height_parts_scale_on_their_own(body, batch):
    aug = DeviceAugment(body, replace(TrainConfig(), aug_device_p=1.0, aug_hold_scale=0.0, aug_height_cm=6.0))
    out = aug(batch, torch.Generator().manual_seed(0), torch.arange(32))
    move = (out["obs"][..., 6:9] - batch["obs"][..., 6:9]).norm(dim=-1)
    assert float(move[:, 1:].mean()) < 0.005  # tracking noise only: no hold error
    _h0, coef = height_mapping(body)
    err = (out["cond_betas"].double().numpy() - batch["betas"].double().numpy()) @ coef
    assert 0.03 < float(np.abs(err).mean()) < 0.08  # about 6 cm of calibration error (mean |N(0, 6)| = 4.8)
