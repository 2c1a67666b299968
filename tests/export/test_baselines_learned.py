"""Nearest neighbour and the MLP baselines on synthetic data."""

import numpy as np
import pytest
import torch
from flag_avatar.baselines import train as store
from flag_avatar.baselines.nearest import NearestNeighbour
from flag_avatar.body.stick import StickBody
from flag_avatar.data.split import open_split as load_split
from flag_avatar.evaluate.synthetic import write_dataset
from flag_avatar.model.affine import AffineFlow


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    body = StickBody.default()
    write_dataset(root, body, clips=4, frames=30)
    return body, load_split(root, "train"), load_split(root, "test"), root


def test_nearest_neighbour_returns_the_exact_training_match(data):
    _, train, _, _ = data
    nn = NearestNeighbour(train.obs, train.pose)
    idx = torch.tensor([0, 17, 101, len(train) - 1])
    # Small key batches so the running minimum crosses batch boundaries.
    got = nn.index(train.obs[idx], query_batch=3, key_batch=50)
    assert got.tolist() == idx.tolist()
    torch.testing.assert_close(nn.predict(train.obs[idx]), train.pose[idx].reshape(4, -1))


def test_nearest_neighbour_rejects_mismatched_training_set(data):
    _, train, _, _ = data
    with pytest.raises(ValueError, match="one pose per observation"):
        NearestNeighbour(train.obs, train.pose[:-1])


def test_regressor_learns_and_round_trips(data, tmp_path):
    body, train, test, root = data
    # A generous time budget so the step cap is what stops training, even on a loaded machine.
    budget = store.Budget(minutes=10.0, max_steps=150, batch=64, hidden=64, depth=2)
    reg, info = store.train_regressor(train, body, budget)
    assert info["steps"] == 150
    with torch.no_grad():
        before = store.regressor_loss(
            store.Regressor(64, 2), body, test.obs, test.betas, test.pose, test.joints
        )
        after = store.regressor_loss(reg, body, test.obs, test.betas, test.pose, test.joints)
    assert after < 0.7 * before
    flow = AffineFlow.fit({k: v for k, v in np.load(root / "train.npz").items()})
    lat, linfo = store.train_latent(
        train, flow, store.Budget(minutes=10.0, max_steps=50, batch=64, hidden=32, depth=2)
    )
    assert linfo["frames"] == len(train)
    path = store.save(tmp_path / "b.pt", store.Baselines(reg, lat, {"flow_sha256": "abc"}))
    loaded = store.load(path)
    assert loaded.meta == {"flow_sha256": "abc"}
    with torch.no_grad():
        torch.testing.assert_close(loaded.regressor(test.obs, test.betas), reg(test.obs, test.betas))
        torch.testing.assert_close(loaded.latent(test.obs, test.betas), lat(test.obs, test.betas))
    pose = reg(test.obs[:3], test.betas[:3])
    assert pose.shape == (3, 66)


def test_baselines_file_is_checked(tmp_path):
    bad = tmp_path / "bad.pt"
    torch.save({"format": "something else"}, bad)
    with pytest.raises(ValueError, match="not a baselines file"):
        store.load(bad)
    with pytest.raises(FileNotFoundError):
        store.load(tmp_path / "missing.pt")


def test_the_regressor_with_a_weight_average_keeps_the_average_it_validated(data):
    body, train, test, _ = data
    kept = {}
    for ema in (0.0, 0.9):
        budget = store.Budget(minutes=10.0, max_steps=60, batch=64, hidden=32, depth=2, eval_every=60,
                              ema=ema)
        kept[ema] = store.train_regressor(train, body, budget, val=test)
    (plain, _), (averaged, info) = kept[0.0], kept[0.9]
    assert info["ema"] == 0.9 and info["selected_step"] == 60
    # Same steps (the average does not steer training), other weights kept: the average's.
    assert any(not torch.equal(p, q) for p, q in zip(plain.parameters(), averaged.parameters(), strict=True))
    assert store.validation_mpjpe_mm(averaged, body, test) == pytest.approx(info["val_mpjpe_mm"], abs=0.01)


def test_the_temporal_regressors_foot_speed_term_is_the_feet_error_speed_on_the_pairs(data):
    from flag_avatar import rotations as R
    from flag_avatar.body.kinematics import fk
    from flag_avatar.data.contacts import FOOT_JOINTS
    from flag_avatar.model.losses import error_speed

    body, train, _, _ = data
    idx = torch.arange(8, 16)
    pairs = torch.cat([idx, idx - 1])  # frames t, then t - 1 of the same clips
    pose, joints, betas = train.pose[pairs], train.joints[pairs], train.betas[pairs]
    rot = R.axis_angle_to_matrix(pose.reshape(-1, 22, 3) + 0.05 * torch.randn(len(pairs), 22, 3))
    loss = [store.rotations_loss(rot, body, betas, pose, joints, 3.0, 1.0, 0.0, 30.0, w) for w in (0.0, 2.0)]
    pred, _ = fk(body, betas, R.matrix_to_axis_angle(rot))
    feet = error_speed(pred, joints, 30.0, FOOT_JOINTS)
    assert float(feet) > 0
    assert float(loss[1] - loss[0]) == pytest.approx(2.0 * float(feet), rel=1e-4)
