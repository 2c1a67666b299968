"""Training CLI on a tiny synthetic dataset: all stages run, outputs are written, resume is exact."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
import torch
from flag_avatar import train
from flag_avatar.model import FlagModel, load_inference
from flag_avatar.model.synthetic import write_synthetic_dataset


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_synthetic_dataset(tmp_path_factory.mktemp("dataset"), n_train=300, n_val=64, n_test=8)


def _run(data: Path, out: Path, *extra: str) -> int:
    return train.main(["--config", "tiny", "--data", str(data), "--out", str(out), "--fk", "simple",
                       "--quiet", "--threads", "1", *extra])


def _rows(path: Path) -> list[list[str]]:
    with path.open() as f:
        return [r[1:] for r in csv.reader(f)]  # wall-clock seconds differ between runs


@pytest.fixture(scope="module")
def straight(dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("straight")
    assert _run(dataset, out) == 0
    return out


def test_all_stages_write_their_outputs(straight: Path) -> None:
    for name in ("checkpoint.pt", "flow.pt", "lra.pt", "vis_flow.pt", "vis_lra.pt", "model.pt", "log.csv",
                 "loss.png"):
        assert (straight / name).stat().st_size > 0, name
    rows = list(csv.DictReader((straight / "log.csv").open()))
    stages = {r["stage"] for r in rows}
    assert stages == set(train.STAGES)
    val = {(r["stage"], r["metric"]) for r in rows if r["split"] == "val"}
    for key in [
        ("flow", "nll"),
        ("lra", "mpjpe_mu_mm"),
        ("lra", "mpjpe_zero_mm"),
        ("vis_lra", "lra_nll_drop"),
    ]:
        assert key in val, key
    flow_nll = [float(r["value"]) for r in rows if r["stage"] == "flow" and r["split"] == "val"
                and r["metric"] == "nll"]
    assert flow_nll[-1] < flow_nll[0]  # training does something
    inf = load_inference(straight / "model.pt")
    obs, betas, vis = torch.zeros(2, 3, 9), torch.zeros(2, 10), torch.ones(2, 2)
    mu, _ = inf.lra(obs, betas, vis)
    assert inf.generate(mu, obs, betas, vis).shape == (2, 66)


def test_resume_reproduces_an_uninterrupted_run(dataset: Path, straight: Path, tmp_path: Path) -> None:
    out = tmp_path / "resumed"
    assert _run(dataset, out, "--stop-after", "37") == 0  # interrupted mid-LRA (30 flow steps + 7)
    assert not (out / "model.pt").exists()
    with pytest.raises(train.TrainError, match="--resume"):
        _run(dataset, out)
    assert _run(dataset, out, "--stop-after", "1", "--resume") == 0
    assert _run(dataset, out, "--resume") == 0
    a = FlagModel.load(straight / "model.pt").state_dict()
    b = FlagModel.load(out / "model.pt").state_dict()
    for k in a:
        assert torch.allclose(a[k], b[k], atol=1e-6), k
    assert _rows(straight / "log.csv") == _rows(out / "log.csv")


def test_stages_can_run_one_by_one(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "staged"
    with pytest.raises(train.TrainError, match="needs flow"):
        _run(dataset, out, "--stage", "lra")
    assert _run(dataset, out, "--stage", "flow") == 0
    assert _run(dataset, out, "--stage", "lra", "--stop-after", "3") == 0
    with pytest.raises(train.TrainError, match="half done"):
        _run(dataset, out, "--stage", "lra")
    assert _run(dataset, out, "--stage", "lra", "--resume") == 0
    assert _run(dataset, out, "--stage", "visibility") == 0
    assert (out / "model.pt").exists()


def test_missing_dataset_is_reported(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _run(tmp_path / "nope", tmp_path / "out") == 2
    assert "train.npz: not found" in capsys.readouterr().err


def test_a_spiking_or_non_finite_batch_is_skipped(dataset: Path, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    real = train.Trainer._flow_losses

    def spiky(self: train.Trainer, *args: object) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        parts, loss = real(self, *args)  # type: ignore[arg-type]
        if self.step == 20:
            loss = loss * 1e6
        if self.step == 21:
            loss = loss * float("nan")
        return parts, loss

    monkeypatch.setattr(train.Trainer, "_flow_losses", spiky)
    out = tmp_path / "spiky"
    assert _run(dataset, out, "--stage", "flow") == 0
    rows = list(csv.DictReader((out / "log.csv").open()))
    skipped = {int(r["step"]): float(r["value"]) for r in rows
               if r["stage"] == "flow" and r["split"] == "train" and r["metric"] == "skipped"}
    assert skipped[25] == pytest.approx(2 / 25) and skipped[30] == 0.0
    weights = FlagModel.load(out / "flow.pt").state_dict()
    assert all(bool(torch.isfinite(v).all()) for v in weights.values() if v.is_floating_point())
