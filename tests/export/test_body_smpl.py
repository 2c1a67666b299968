"""convert-smpl on synthetic files in SMPL's and SMPL-H's published layouts (npz, and pkl with
scipy.sparse or legacy chumpy arrays), checked against an independent SMPL forward pass."""

from __future__ import annotations

import pickle
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse
import torch
from flag_avatar import rotations as R
from flag_avatar.body import BodyAssetError, BodyModel
from flag_avatar.body.__main__ import main as cli
from flag_avatar.body.smpl import convert_smpl, synthetic_smpl


def smpl_reference(m: dict, betas: np.ndarray, pose22: np.ndarray) -> np.ndarray:
    """Textbook SMPL LBS over all of the file's joints (those beyond 22 unposed), float64."""
    parents = m["kintree_table"][0].astype(np.int64)
    nj = parents.shape[0]
    pose = np.zeros((nj, 3))
    pose[:22] = pose22.reshape(22, 3)
    rot = R.axis_angle_to_matrix(torch.from_numpy(pose)).numpy()
    v = m["v_template"] + m["shapedirs"][:, :, :10] @ betas
    feat = (rot[1:] - np.eye(3)).reshape(-1)
    v = v + m["posedirs"] @ feat
    jr = m["J_regressor"].toarray() if scipy.sparse.issparse(m["J_regressor"]) else m["J_regressor"]
    rest = jr @ (m["v_template"] + m["shapedirs"][:, :, :10] @ betas)
    G = np.zeros((nj, 4, 4))
    for j in range(nj):
        local = np.eye(4)
        local[:3, :3] = rot[j]
        local[:3, 3] = rest[j] - (rest[parents[j]] if j else 0.0)
        G[j] = local if j == 0 else G[parents[j]] @ local
    A = G.copy()
    A[:, :3, 3] -= np.einsum("jab,jb->ja", G[:, :3, :3], rest)
    T = np.einsum("vj,jab->vab", m["weights"], A)
    return np.einsum("vab,vb->va", T[:, :3, :3], v) + T[:, :3, 3]


@pytest.fixture(params=[(24, 10, "npz"), (52, 16, "npz"), (24, 10, "pkl"), (52, 16, "pkl")], ids=str)
def model_file(request, tmp_path: Path) -> tuple[dict, Path]:
    nj, ns, ext = request.param
    m = synthetic_smpl(num_joints=nj, num_shapes=ns, seed=nj)
    path = tmp_path / f"model.{ext}"
    if ext == "npz":
        np.savez(path, **m)
    else:
        data = dict(m, J_regressor=scipy.sparse.csc_matrix(m["J_regressor"]))
        with path.open("wb") as fh:
            pickle.dump(data, fh, protocol=2)
    return m, path


def test_convert_matches_smpl(model_file: tuple[dict, Path], tmp_path: Path) -> None:
    m, path = model_file
    out = tmp_path / "smpl.bin"
    assert cli(["convert-smpl", str(path), "--out", str(out)]) == 0
    body = BodyModel.load(out)
    assert body.num_vertices == m["v_template"].shape[0]
    assert body.posedirs is not None and body.posedirs.shape == (body.num_vertices, 3, 189)
    assert float((body.skin_weights.sum(1) - 1).abs().max()) < 1e-6
    assert body.header["body_version"].endswith("+smpl") and body.header["uv"] == "none"
    jr = m["J_regressor"]
    np.testing.assert_allclose(body.joints_template.numpy(), jr[:22] @ m["v_template"], atol=1e-6)
    # weights of joints >= 22 (hand / finger joints) now sit on the wrists
    owner = np.repeat(np.arange(m["kintree_table"].shape[1]), 6)
    beyond = owner >= 22
    if beyond.any():
        assert bool(
            torch.isin(body.skin_indices[torch.from_numpy(beyond)][:, 0], torch.tensor([20, 21])).all()
        )
    g = np.random.default_rng(1)
    for scale in (0.0, 0.5):
        betas = g.normal(size=10)
        pose = scale * g.normal(size=66)
        ours = body(torch.tensor(betas)[None].float(), torch.tensor(pose)[None].float()).vertices[0].numpy()
        np.testing.assert_allclose(ours, smpl_reference(m, betas, pose), atol=2e-5)


def test_convert_can_drop_posedirs(tmp_path: Path) -> None:
    m = synthetic_smpl()
    np.savez(tmp_path / "m.npz", **m)
    a = convert_smpl(tmp_path / "m.npz", tmp_path / "m.bin", posedirs=False)
    assert "posedirs" not in a.arrays and BodyModel.load(tmp_path / "m.bin").posedirs is None


def test_legacy_chumpy_pickle(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Legacy SMPL pickles store chumpy arrays; pickle one without chumpy installed.
    mod = types.ModuleType("chumpy.ch")

    class Ch:
        def __init__(self, x: np.ndarray) -> None:
            self.x = x

    Ch.__module__, Ch.__qualname__ = "chumpy.ch", "Ch"
    mod.Ch = Ch  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "chumpy", types.ModuleType("chumpy"))
    monkeypatch.setitem(sys.modules, "chumpy.ch", mod)
    m = synthetic_smpl()
    data = dict(m, v_template=Ch(m["v_template"]), shapedirs=Ch(m["shapedirs"]), posedirs=Ch(m["posedirs"]))
    with (tmp_path / "legacy.pkl").open("wb") as fh:
        pickle.dump(data, fh, protocol=2)
    monkeypatch.delitem(sys.modules, "chumpy.ch")
    monkeypatch.delitem(sys.modules, "chumpy")
    a = convert_smpl(tmp_path / "legacy.pkl", tmp_path / "legacy.bin")
    np.testing.assert_allclose(a.arrays["v_template"], m["v_template"], atol=1e-6)


def test_bad_smpl_files_name_the_field(tmp_path: Path) -> None:
    m = synthetic_smpl()
    cases = {
        "J_regressor": {k: v for k, v in m.items() if k != "J_regressor"},
        "kintree_table": dict(m, kintree_table=m["kintree_table"][:, ::-1].copy()),
        "weights": dict(m, weights=m["weights"][:-1]),
        "shapedirs": dict(m, shapedirs=m["shapedirs"][:, :2]),
    }
    for field, data in cases.items():
        np.savez(tmp_path / f"{field}.npz", **data)
        with pytest.raises(BodyAssetError, match=field):
            convert_smpl(tmp_path / f"{field}.npz", tmp_path / "x.bin")
    with pytest.raises(BodyAssetError, match="file"):
        convert_smpl(tmp_path / "missing.npz", tmp_path / "x.bin")
    (tmp_path / "model.obj").write_text("v 0 0 0\n")
    with pytest.raises(BodyAssetError, match=r"\.npz or \.pkl"):
        convert_smpl(tmp_path / "model.obj", tmp_path / "x.bin")
