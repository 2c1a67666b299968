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


def test_a_run_from_another_runs_flow_equals_the_straight_run(dataset: Path, straight: Path,
                                                              tmp_path: Path) -> None:
    out = tmp_path / "forked"
    assert _run(dataset, out, "--from-flow", str(straight / "flow.pt")) == 0
    a = FlagModel.load(straight / "model.pt").state_dict()
    b = FlagModel.load(out / "model.pt").state_dict()
    for k in a:
        assert torch.allclose(a[k], b[k], atol=1e-6), k
    assert _rows(straight / "log.csv") == _rows(out / "log.csv")
    steps = torch.load(out / "model.pt", weights_only=False)["training"]["stage_steps"]
    assert steps == {"flow": 30, "lra": 30, "vis_flow": 10, "vis_lra": 10}


def test_a_run_from_another_runs_flow_trains_its_own_lra(dataset: Path, straight: Path,
                                                         tmp_path: Path) -> None:
    out = tmp_path / "lra-seed1"
    assert _run(dataset, out, "--from-flow", str(straight / "flow.pt"), "--stage", "lra", "--seed", "1",
                "--set", "train.w_lra_pose=3") == 0
    src = FlagModel.load(straight / "flow.pt").state_dict()
    ck = torch.load(out / "checkpoint.pt", weights_only=False)
    assert ck["done"] == ["flow", "lra"] and ck["config"]["train"]["w_lra_pose"] == 3
    for k, v in ck["model"].items():
        if k.startswith("lra."):
            continue
        assert torch.equal(v, src[k]), k  # the flow and the condition statistics are the other run's
    lra_a = FlagModel.load(straight / "lra.pt").state_dict()
    assert any(not torch.allclose(v, lra_a[k]) for k, v in ck["model"].items() if k.startswith("lra."))


def test_from_flow_refuses_what_would_misstate_the_flow(dataset: Path, straight: Path,
                                                        tmp_path: Path) -> None:
    flow = str(straight / "flow.pt")
    with pytest.raises(train.TrainError, match=r"train\.flow_steps"):
        _run(dataset, tmp_path / "a", "--from-flow", flow, "--set", "train.flow_steps=12")
    with pytest.raises(train.TrainError, match="flow stage file"):
        _run(dataset, tmp_path / "b", "--from-flow", str(straight / "model.pt"))
    with pytest.raises(train.TrainError, match="--stage flow"):
        _run(dataset, tmp_path / "c", "--from-flow", flow, "--stage", "flow")
    with pytest.raises(train.TrainError, match="does not exist"):
        _run(dataset, tmp_path / "d", "--from-flow", str(tmp_path / "nope.pt"))
    junk = tmp_path / "junk.pt"
    junk.write_bytes((straight / "flow.pt").read_bytes()[:100])
    with pytest.raises(train.TrainError, match="not a training output"):
        _run(dataset, tmp_path / "e", "--from-flow", str(junk))
    assert not (tmp_path / "a" / "checkpoint.pt").exists()  # nothing written by a refused start
    with pytest.raises(train.TrainError, match="fresh --out"):
        _run(dataset, straight, "--from-flow", flow, "--stage", "lra")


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


def _diverging_after(step: int, monkeypatch: pytest.MonkeyPatch, every_time: bool) -> None:
    """From `step` on, the flow loss reads 10x higher (every such batch is skipped, yet the short-term mean
    climbs away from the running one): in the first attempt only, or in every attempt."""
    real = train.Trainer._flow_losses

    def off(self: train.Trainer, *args: object) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        parts, loss = real(self, *args)  # type: ignore[arg-type]
        if self.step >= step and (every_time or self.rollbacks == 0):
            loss = loss * 10.0
        return parts, loss

    monkeypatch.setattr(train.Trainer, "_flow_losses", off)


def test_a_diverging_stage_is_rolled_back_and_goes_on_slower(dataset: Path, tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    _diverging_after(21, monkeypatch, every_time=False)
    out = tmp_path / "diverging"
    assert _run(dataset, out, "--stage", "flow", "--set", "train.flow_steps=60") == 0
    rows = list(csv.DictReader((out / "log.csv").open()))
    flow = [r for r in rows if r["stage"] == "flow" and r["split"] == "train"]
    # Back to the checkpoint step before it went off (checkpoints every 10 steps in `tiny`).
    assert [(int(r["step"]), float(r["value"])) for r in flow if r["metric"] == "rollback"] == [(20, 1.0)]
    # The rows the diverged steps wrote are gone; after it, the learning rate is halved.
    assert [int(r["step"]) for r in flow if r["metric"] == "lr"] == [25, 50, 60]
    cfg = train.get_config("tiny")
    lr25 = next(float(r["value"]) for r in flow if r["metric"] == "lr" and r["step"] == "25")
    want = 0.5 * train.lr_at(24, 60, cfg.train.flow_lr, cfg.train.warmup)
    assert lr25 == pytest.approx(want, rel=1e-4)
    assert torch.load(out / "checkpoint.pt", weights_only=False)["rollbacks"] == 1
    weights = FlagModel.load(out / "flow.pt").state_dict()
    assert all(bool(torch.isfinite(v).all()) for v in weights.values() if v.is_floating_point())


def test_a_stage_that_keeps_diverging_fails_clearly(dataset: Path, tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    _diverging_after(21, monkeypatch, every_time=True)
    out = tmp_path / "hopeless"
    with pytest.raises(train.TrainError, match="diverged again .* 3 rollbacks"):
        _run(dataset, out, "--stage", "flow", "--set", "train.flow_steps=60")
    assert not (out / "flow.pt").exists()


def test_a_run_with_a_weight_average_resumes_exactly_and_ends_on_the_average(dataset: Path,
                                                                             tmp_path: Path) -> None:
    ema = ("--set", "train.ema=0.9")
    straight, resumed, plain = tmp_path / "straight", tmp_path / "resumed", tmp_path / "plain"
    assert _run(dataset, straight, "--stage", "flow", *ema, "--stop-after", "29") == 0
    average_29 = torch.load(straight / "checkpoint.pt", weights_only=False)["average"]
    assert average_29["updates"] == 29
    assert _run(dataset, straight, "--stage", "flow", *ema, "--resume") == 0
    assert _run(dataset, resumed, "--stage", "flow", *ema, "--stop-after", "17") == 0
    assert _run(dataset, resumed, "--stage", "flow", *ema, "--resume") == 0
    a = FlagModel.load(straight / "flow.pt").state_dict()
    b = FlagModel.load(resumed / "flow.pt").state_dict()
    for k in a:
        assert torch.allclose(a[k], b[k], atol=1e-6), k
    assert _rows(straight / "log.csv") == _rows(resumed / "log.csv")
    # The average does not steer training: the run without it takes the same steps, and its flow.pt is
    # step 30's weights. With it, flow.pt is the step-29 average moved towards them by 1 - d(30).
    assert _run(dataset, plain, "--stage", "flow") == 0
    last = FlagModel.load(plain / "flow.pt")
    d = min(0.9, 31 / 40)
    names = [f"flow.{n}" for n, _ in last.flow.named_parameters()]
    assert len(names) == len(average_29["shadow"])
    for name, shadow in zip(names, average_29["shadow"], strict=True):
        expected = d * shadow + (1 - d) * last.state_dict()[name]
        assert torch.allclose(a[name], expected, atol=1e-6), name
    assert any(not torch.allclose(a[n], last.state_dict()[n]) for n in names)


def test_repeated_set_options_all_apply(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "two-sets"
    sets = ("--set", "train.ema=0.9", "--set", "train.flow_steps=12")
    assert _run(dataset, out, "--stage", "flow", *sets) == 0
    cfg = torch.load(out / "checkpoint.pt", weights_only=False)["config"]["train"]
    assert (cfg["ema"], cfg["flow_steps"]) == (0.9, 12)


def test_device_augmentation_trains_with_the_condition_on_a_calibrated_body(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "device"
    assert _run(dataset, out, "--fk", "body", "--set", "train.aug_device_p=0.5", "train.aug_device_fk=True",
                "train.aug_hold_scale=0.0", "train.flow_steps=20", "train.lra_steps=10") == 0
    assert (out / "model.pt").is_file()
