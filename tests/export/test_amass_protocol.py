"""`python -m flag_avatar.amass` end to end on a synthetic AMASS tree (SMPL+H G layout: subsets, subject
folders, `*_poses.npz` with poses (T, 156), trans, betas (16), mocap_framerate, gender) and a synthetic
SMPL+H model, with tiny training budgets; and the protocols' file selection."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from flag_avatar.amass import protocols as P
from flag_avatar.amass.__main__ import main
from flag_avatar.amass.metrics import METRICS
from flag_avatar.amass.score import score_pose
from flag_avatar.body.model import BodyModel
from flag_avatar.body.smpl import synthetic_smpl
from flag_avatar.data.split import open_split

# subset -> subject folder -> clip stems (AMASS names)
TREE = {
    "CMU": {"01": ["01_01", "01_02", "01_03"], "02": ["02_01", "02_02"]},
    "BioMotionLab_NTroje": {"rub001": ["0000_treadmill_norm", "0001_treadmill_fast"]},
    "MPI_HDM05": {"dg": ["HDM_dg_01-01_01_120", "HDM_dg_01-02_01_120"]},
}


def write_clip(path: Path, frames: int, fps: float, seed: int) -> None:
    """A person standing upright in AMASS's Z-up world, swaying every joint a little, walking along y."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / fps
    poses = np.zeros((frames, 156))
    poses[:, :3] = [np.pi / 2, 0.0, 0.0]
    phase = rng.uniform(0, 2 * np.pi, 153)
    poses[:, 3:] = 0.2 * np.sin(2 * np.pi * 0.7 * t[:, None] + phase)
    trans = np.stack([0.1 * np.sin(t), 0.8 * t, np.full(frames, 0.9)], axis=1)
    np.savez(path, poses=poses, trans=trans, betas=rng.normal(size=16), mocap_framerate=np.array(fps),
             gender=np.array("male"), dmpls=np.zeros((frames, 8)))


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("amass")
    seed = 0
    for subset, subjects in TREE.items():
        for subject, stems in subjects.items():
            (root / subset / subject).mkdir(parents=True)
            for stem in stems:
                seed += 1
                write_clip(root / subset / subject / f"{stem}_poses.npz", 90 + 6 * seed, (120.0, 60.0)[seed % 2],
                           seed)
            np.savez(root / subset / subject / "shape.npz", betas=np.zeros(16), gender=np.array("male"))
    return root


@pytest.fixture(scope="module")
def smplh(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("smplh")
    (folder / "male").mkdir()
    np.savez(folder / "male" / "model.npz", **synthetic_smpl(num_joints=52, num_shapes=16, seed=3))
    return folder


def write_lists(root: Path, tree: Path) -> Path:
    """AvatarPoser's layout: <subset>/{train,test}_split.txt, the last clip of each subject tested."""
    for subset, subjects in TREE.items():
        (root / subset).mkdir(parents=True)
        train = [f"{subset}/{s}/{c}_poses.npz" for s, cs in subjects.items() for c in cs[:-1]]
        test = [f"{subset}/{s}/{cs[-1]}_poses.npz" for s, cs in subjects.items()]
        (root / subset / "train_split.txt").write_text("\n".join([*train, f"{subset}/x/shape.npz"]) + "\n")
        (root / subset / "test_split.txt").write_text("\n".join(test) + "\n")
    return root


TINY = ["--frame-config", "tiny", "--temporal-config", "tiny-temporal", "--regressor-minutes", "0.05",
        "--regressor-steps", "20", "--temporal-regressor-steps", "20", "--regressor-window", "6",
        "--eval-every", "10", "--val-frames", "64", "--quiet",
        "--set", "train.flow_steps=8", "train.lra_steps=4", "train.vis_flow_steps=0", "train.vis_lra_steps=0",
        "train.eval_every=4", "train.ckpt_every=100"]


def test_protocol1_end_to_end(tmp_path: Path, tree: Path, smplh: Path) -> None:
    lists = write_lists(tmp_path / "lists", tree)
    out = tmp_path / "run"
    argv = ["protocol1", "--amass", str(tree), "--smplh", str(smplh), "--lists", str(lists), "--out", str(out)]
    assert main([*argv, *TINY]) == 0
    res = json.loads((out / "results.json").read_text())
    assert res["protocol"] == "protocol1"
    # 5 listed training files (shape.npz skipped): every 20th validates, at least one -> 4 + 1; 4 test
    assert res["files"] == {"train": 4, "val": 1, "test": 4}
    assert res["dataset"]["test"]["clips"] == 4 and res["test_clips"] == 4
    assert list(res["methods"]) == ["flag_mu", "flag_temporal_mu", "mlp_regressor", "temporal_regressor",
                                    "nearest_neighbour", "analytic_ik"]
    for name, figures in res["methods"].items():
        assert set(figures) == set(METRICS), name
        assert all(np.isfinite(v) and v >= 0 for v in figures.values()), (name, figures)
        # head-aligned like AGRoL: every method's errors are finite and the hands are tracked inputs
        assert figures["mpjpe"] < 100, (name, figures)
    assert res["ground_truth"]["jitter"] > 0 and res["missing"] == {}
    # The arm IK reaches the tracked wrists: placement (head on the tracked head, world frame) is right.
    assert res["methods"]["analytic_ik"]["hand_pe"] < 1.0
    # The truth's own poses score zero through the same FK, placement and per-clip means.
    body = BodyModel.load(out / "body.bin")
    test = open_split(out / "dataset", "test")
    oracle = score_pose(body, test, test.pose.reshape(len(test), -1))
    assert oracle["mpjpe"] < 0.01 and oracle["mpjre"] < 1e-3 and oracle["mpjve"] < 0.1
    assert oracle["jitter"] == pytest.approx(res["ground_truth"]["jitter"], rel=1e-3)
    assert (out / "body.bin").is_file() and (out / "flag" / "model.pt").is_file()
    md = (out / "results.md").read_text()
    assert "| flag_mu: FLAG (per frame)" in md and "MPJRE (deg)" in md and "Jitter (10^2 m/s^3)" in md
    assert "| AvatarPoser (Jiang et al., ECCV 2022) | n/v | 4.18 |" in md
    # A second run reuses the dataset and the trained weights and scores the same.
    assert main([*argv, *TINY]) == 0
    again = json.loads((out / "results.json").read_text())
    assert again["methods"] == res["methods"]


def test_protocol2_variants_select_whole_subsets(tmp_path: Path, tree: Path) -> None:
    lists = write_lists(tmp_path / "lists", tree)
    cross = P.protocol2_cross("CMU", lists)
    assert sorted(cross.test) == sorted(f"CMU/{s}/{c}_poses.npz" for s, cs in TREE["CMU"].items() for c in cs)
    assert all(not f.startswith("CMU/") for f in cross.train + cross.val)
    assert len(cross.train) + len(cross.val) == 4
    # AGRoL's: the twelve training subsets and the two test subsets scanned from the tree
    for subset in (*P.AGROL_TRAIN, *P.AGROL_TEST):
        if subset not in TREE:
            (tree / subset / "s1").mkdir(parents=True, exist_ok=True)
            write_clip(tree / subset / "s1" / "a_poses.npz", 40, 60.0, 99)
    agrol = P.protocol2_agrol(tree)
    assert sorted(agrol.test) == ["HumanEva/s1/a_poses.npz", "Transitions_mocap/s1/a_poses.npz"]
    assert len(agrol.train) + len(agrol.val) == 9 + 9 and not any("shape" in f for f in agrol.train)


def test_checked_in_protocol1_lists() -> None:
    p = P.protocol1()
    counts = {s: {k: len(v) for k, v in P.subset_lists(s).items()} for s in P.PROTOCOL1_SUBSETS}
    assert counts["CMU"] == {"train": 1867, "test": 207}
    assert counts["MPI_HDM05"] == {"train": 193, "test": 22}
    assert counts["BioMotionLab_NTroje"] == {"train": 2754, "test": 307}
    assert not set(p.train) & set(p.test) and not set(p.val) & set(p.test) and not set(p.train) & set(p.val)
    assert all(f.split("/")[0] in P.PROTOCOL1_SUBSETS and f.endswith("_poses.npz") for f in p.train + p.test)


def test_errors_name_the_field(tmp_path: Path, tree: Path, smplh: Path) -> None:
    lists = write_lists(tmp_path / "lists", tree)
    (lists / "CMU" / "test_split.txt").write_text("CMU/09/09_01_poses.npz\n")
    argv = ["protocol1", "--amass", str(tree), "--smplh", str(smplh), "--lists", str(lists),
            "--out", str(tmp_path / "o"), *TINY]
    with pytest.raises(P.ProtocolError, match=r"^test: 1 of 3 listed files are not under"):
        P.resolve(tree, P.protocol1(lists).test, "test")
    assert main(argv) == 2
    with pytest.raises(P.ProtocolError, match=r"^lists: .* in both train and test"):
        (lists / "CMU" / "test_split.txt").write_text("CMU/01/01_01_poses.npz\n")
        P.protocol1(lists)
    with pytest.raises(P.ProtocolError, match=r"^test: must be one of"):
        P.protocol2_cross("HumanEva", lists)
    with pytest.raises(P.ProtocolError, match=r"^amass: no folder"):
        P.scan_subset(tmp_path, "KIT")


def test_protocol2_is_checked_in_as_data():
    """Both variants of protocol 2 come from lists/protocol2/*.json: the cross variants use protocol 1's
    subsets whole, each held out once; AGRoL's tests on subsets it never trains on."""
    import json

    cross = json.loads((P.LISTS / "protocol2" / "cross.json").read_text())["variants"]
    assert set(cross) == set(P.PROTOCOL1_SUBSETS)
    for held, v in cross.items():
        assert v["test"] == [held] and sorted(v["train"] + v["test"]) == sorted(P.PROTOCOL1_SUBSETS)
        p = P.protocol2_cross(held)
        assert not set(p.train) & set(p.test)
    agrol = json.loads((P.LISTS / "protocol2" / "agrol.json").read_text())
    assert (tuple(agrol["train"]), tuple(agrol["test"])) == (P.AGROL_TRAIN, P.AGROL_TEST)
    assert len(P.AGROL_TRAIN) == 12 and not set(P.AGROL_TRAIN) & set(P.AGROL_TEST)
