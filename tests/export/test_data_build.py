"""The build end to end on a tiny source folder: split files, schema, a bad file reported and skipped."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from data_synthetic import SYNTHETIC_MAP, synthetic_source
from flag_avatar.body.model import BodyModel
from flag_avatar.data import build as B
from flag_avatar.data.dataset import load_split
from flag_avatar.data.joint_maps import JOINT_MAPS
from flag_avatar.data.retarget import TargetSkeleton

BODY = Path(__file__).resolve().parents[2] / "public" / "models" / "body.bin"


def test_build_writes_splits_and_skips_bad_files(tmp_path, monkeypatch):
    target = TargetSkeleton.from_body(BodyModel.load(BODY))
    # Stand the synthetic skeleton in for ReActIdle, whose clip names decide the splits.
    monkeypatch.setitem(JOINT_MAPS, "reactidle", dataclasses.replace(SYNTHETIC_MAP, source="reactidle"))
    folder = tmp_path / "mocap" / "reactidle-acted"
    folder.mkdir(parents=True)
    (folder / "001_acted.bvh").write_text(synthetic_source(target, frames=48, fps=24.0, seed=1).text)
    (folder / "013_acted.bvh").write_text(synthetic_source(target, frames=60, fps=24.0, seed=2).text)
    good = synthetic_source(target, frames=30, seed=3).text.splitlines()
    (folder / "011_acted.bvh").write_text("\n".join(good[:-2]) + "\n")  # truncated motion
    (folder / "099_acted.bvh").write_text("\n".join(good) + "\n")  # in no split list
    out = tmp_path / "out"
    report = B.build(mocap=tmp_path / "mocap", out=out, sources=("reactidle",), workers=1)
    assert report["splits"]["train"]["reactidle"] == {"clips": 1, "frames": 59}
    assert report["splits"]["test"]["reactidle"] == {"clips": 1, "frames": 74}
    assert report["splits"]["val"]["reactidle"] == {"clips": 0, "frames": 0}
    assert len(report["skipped"]) == 1 and "reactidle-acted/011_acted.bvh" in report["skipped"][0]
    assert "truncated motion" in report["skipped"][0]
    assert report["unsplit"] == ["reactidle-acted/099_acted"]
    test = load_split("test", out)
    assert test["clip_names"].tolist() == ["reactidle-acted/013_acted"]
    assert np.all(test["source"] == 2) and test["pose"].shape == (74, 22, 3)
    assert load_split("val", out)["pose"].shape == (0, 22, 3)
    assert (
        json.loads((out / "report.json").read_text())["clips"]["reactidle-acted/001_acted"]["split"]
        == "train"
    )
    with pytest.raises(FileNotFoundError, match="neither"):
        B.resolve_source(tmp_path, "cmu")


def test_commercial_sources_build_into_their_own_folder(monkeypatch, tmp_path):
    from flag_avatar.data import __main__ as cli

    calls = []

    def fake_build(**kwargs):
        calls.append(kwargs)
        return {"splits": {}, "errors": {}, "skipped": [], "wall_seconds": 0.0}

    monkeypatch.setattr(cli, "build", fake_build)
    assert cli.main(["build", "--sources", "commercial", "--mocap", str(tmp_path)]) == 0
    assert calls[-1]["sources"] == ("cmu", "reactidle", "hdm05", "cmu-dance")
    assert "bandai" not in calls[-1]["sources"]
    assert calls[-1]["out"] == cli.DEFAULT_OUT.with_name("dataset-commercial") != cli.DEFAULT_OUT
    assert cli.main(["build", "--sources", "commercial", "--out", str(tmp_path / "x")]) == 0
    assert calls[-1]["out"] == tmp_path / "x"
    assert cli.main(["build", "--sources", "hdm05", "cmu"]) == 0
    assert calls[-1]["sources"] == ("hdm05", "cmu") and calls[-1]["out"] == cli.DEFAULT_OUT
    with pytest.raises(SystemExit):
        cli.main(["build", "--sources", "commercial", "bandai"])
    with pytest.raises(SystemExit):
        cli.main(["build", "--sources", "amass"])
