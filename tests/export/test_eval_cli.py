"""`python -m flag_avatar.evaluate` end to end on a tiny synthetic dataset and stand-in models."""

import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from flag_avatar import train as flag_train
from flag_avatar.baselines import cli as baselines_cli
from flag_avatar.baselines import train as baselines_store
from flag_avatar.body.stick import StickBody
from flag_avatar.evaluate import cli
from flag_avatar.evaluate.synthetic import make_split, write_dataset
from flag_avatar.model.affine import AffineFlow

ROOT = Path(__file__).resolve().parents[2]
METHODS = {
    "flag_mu",
    "flag_zero",
    "flag_mlp_latent",
    "mlp_regressor",
    "nearest_neighbour",
    "analytic_ik",
    "flag_no_intermediate_supervision",
    "flag_mu_fit_latent",
    "flag_mu_ik",
    "flag_mu_fit_latent_ik",
    "flag_mu_filtered",
    "flag_temporal_mu",
    "temporal_regressor",
    "flag_mu_planted",
    "flag_temporal_planted",
}
METRICS = ("mpjpe_upper_cm", "mpjpe_full_cm", "mpjpe_full_head_aligned_cm", "hand_error_cm", "jitter")
FAST = [
    "--max-frames",
    "96",
    "--window",
    "16",
    "--analysis-frames",
    "64",
    "--calibration-frames",
    "32",
    "--samples",
    "3",
    "--opt-frames",
    "8",
    "--opt-iters",
    "3",
    "--threads",
    "1",
]


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    root = tmp_path_factory.mktemp("eval")
    body = StickBody.default()
    body.save(root / "body.pt")
    write_dataset(root / "data", body, clips=6, frames=40)
    train = {k: v for k, v in np.load(root / "data" / "train.npz").items()}
    AffineFlow.fit(train).save(root / "flag.pt")
    # A second, differently fitted stand-in plays the ablation.
    AffineFlow.fit(make_split(body, 4, 40, seed=99)).save(root / "ablation.pt")
    rc = baselines_cli.main(
        [
            "train",
            "--data",
            str(root / "data"),
            "--body",
            str(root / "body.pt"),
            "--checkpoint",
            str(root / "flag.pt"),
            "--out",
            str(root / "baselines.pt"),
            "--minutes",
            "10",
            "--max-steps",
            "30",
            "--batch",
            "32",
            "--hidden",
            "32",
            "48",
            "--depth",
            "1",
            "--augment",
            "off",
            "--eval-every",
            "10",
            "--threads",
            "1",
        ]
    )
    assert rc == 0
    rc = baselines_cli.main(["temporal", "--data", str(root / "data"), "--body", str(root / "body.pt"),
                             "--out", str(root / "temporal-regressor.pt"), "--window", "6",
                             "--max-steps", "20", "--eval-every", "10", "--hidden", "32", "--batch", "32",
                             "--augment", "off"])
    assert rc == 0
    rc = flag_train.main(["--config", "tiny-temporal", "--data", str(root / "data"),
                          "--out", str(root / "temporal"), "--fk", "simple", "--quiet", "--threads", "1",
                          "--no-augment"])
    assert rc == 0
    return root


def _train(root: Path, *extra: str) -> list[str]:
    """`baselines train` on the workspace's data and body."""
    return ["train", "--data", str(root / "data"), "--body", str(root / "body.pt"), *extra]


def test_baselines_pick_the_regressor_with_the_lowest_validation_error(workspace):
    meta = baselines_store.load(workspace / "baselines.pt").meta["regressor"]
    search = meta["search"]
    assert [(r["hidden"], r["augment"]) for r in search] == [(32, False), (48, False)]
    assert meta["val_mpjpe_mm"] == min(r["val_mpjpe_mm"] for r in search)
    assert all(0 < r["selected_step"] <= r["steps"] for r in search)


def test_keeping_the_regressor_keeps_its_seed_and_weights(workspace, tmp_path):
    out = tmp_path / "baselines.pt"
    shutil.copy(workspace / "baselines.pt", out)
    before = baselines_store.load(out)
    assert before.meta["regressor"]["seed"] == 0
    # trained with seed 0; the latent MLP is retrained here with another seed
    rc = baselines_cli.main(_train(workspace, "--checkpoint", str(workspace / "flag.pt"), "--out", str(out),
                                   "--keep-regressor", "--max-steps", "5", "--batch", "32", "--seed", "7",
                                   "--augment", "off"))
    assert rc == 0
    after = baselines_store.load(out)
    assert after.meta["seed"] == 7 and after.meta["regressor"]["seed"] == 0
    assert after.meta["regressor"]["val_mpjpe_mm"] == before.meta["regressor"]["val_mpjpe_mm"]
    kept = zip(before.regressor.state_dict().values(), after.regressor.state_dict().values(), strict=True)
    assert all(torch.equal(a, b) for a, b in kept)


def test_no_latent_trains_the_regressor_only(workspace, tmp_path, capsys):
    common = _train(workspace, "--checkpoint", str(workspace / "flag.pt"), "--max-steps", "5",
                    "--batch", "32", "--augment", "off")
    out = tmp_path / "baselines.pt"
    assert baselines_cli.main([*common, "--out", str(out), "--no-latent", "--hidden", "32"]) == 0
    b = baselines_store.load(out)
    assert b.regressor is not None and b.latent is None
    assert b.meta["latent"] == {"missing": "not trained (--no-latent)"} and "flow" not in b.meta
    assert baselines_cli.main([*common, "--out", str(out), "--no-latent", "--keep-regressor"]) == 2
    assert "nothing to train" in capsys.readouterr().err


def test_baselines_refuse_augmentation_without_a_shape_space(workspace, capsys):
    rc = baselines_cli.main(_train(workspace, "--out", str(workspace / "unused.pt"), "--augment", "on"))
    assert rc == 2 and "--augment off" in capsys.readouterr().err
    assert not (workspace / "unused.pt").exists()


def test_select_scores_candidates_on_validation(workspace, capsys):
    from flag_avatar.evaluate import select

    rc = select.main(["--flag", str(workspace / "flag.pt"), str(workspace / "ablation.pt"),
                      "--regressor", str(workspace / "baselines.pt"), "--data", str(workspace / "data"),
                      "--body", str(workspace / "body.pt")])
    assert rc == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert [r.split(" | ")[1] for r in rows] == ["regressor", "z = mu_H", "z = 0", "z = mu_H", "z = 0"]
    full = []
    for i, r in enumerate(rows):
        cells = r.strip(" |").split(" | ")
        values = [float(v) for v in cells[2:7]]
        assert len(values) == 5 and all(0 < v < 1000 for v in values)
        full.append(values[0])
        # Each row against the first: the difference of the two full-body means, inside its interval.
        if i == 0:
            assert cells[7] == "—"
        else:
            m = re.fullmatch(r"([+-][\d.]+) \[([+-][\d.]+), ([+-][\d.]+)\]", cells[7])
            assert m, cells[7]
            diff, low, high = map(float, m.groups())
            assert diff == pytest.approx(full[i] - full[0], abs=2e-3) and low <= diff <= high
    assert out.startswith("val: ") and "ground-truth jitter" in out.splitlines()[0]


def test_select_runs_the_pose_space_fit(workspace, capsys):
    from flag_avatar.evaluate import select

    rc = select.main(["--flag", str(workspace / "flag.pt"), "--pose-fit", "12",
                      "--data", str(workspace / "data"), "--body", str(workspace / "body.pt")])
    assert rc == 0
    lines = capsys.readouterr().out.splitlines()
    head = lines.index("pose-space fit (Eq. 9) from z = mu_H, 12 frames, full-body MPJPE cm:")
    start, low, end = (float(v) for v in re.findall(r"(?:start|lowest|end) ([0-9.]+)", lines[head + 1]))
    assert low <= min(start, end) and 0 < low < 1000


def test_select_tries_latent_fit_settings(workspace, capsys):
    from flag_avatar.evaluate import select

    rc = select.main(["--flag", str(workspace / "flag.pt"), "--fit", "default",
                      "prior=origin,sigma_rotation=0.5", "--data", str(workspace / "data"),
                      "--body", str(workspace / "body.pt")])
    assert rc == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| ") and "---" not in line]
    assert [r.split(" | ")[1] for r in rows[1:]] == ["z = mu_H", "z = 0", "fit default",
                                                   "fit prior=origin,sigma_rotation=0.5"]
    hand = rows[0].strip(" |").split(" | ").index("hand_error")
    mu, fit = (float(rows[k].strip(" |").split(" | ")[hand]) for k in (1, 3))
    assert fit < mu  # the fit brings the wrists in
    with pytest.raises(SystemExit, match="field of LatentFitConfig"):
        select.main(["--flag", str(workspace / "flag.pt"), "--fit", "sigma=1",
                     "--data", str(workspace / "data")])


def _args(root: Path, out: Path, **over: str) -> list[str]:
    opts = {
        "--checkpoint": root / "flag.pt",
        "--ablation-checkpoint": root / "ablation.pt",
        "--baselines": root / "baselines.pt",
        "--temporal-checkpoint": root / "temporal" / "model.pt",
        "--temporal-regressor": root / "temporal-regressor.pt",
        "--data": root / "data",
        "--body": root / "body.pt",
        "--out-md": out / "results.md",
        "--out-json": out / "results.json",
        "--img-dir": out / "img",
        "--contacts": root / "no-contact-net.pt",
    }
    opts.update(over)
    return [str(x) for kv in opts.items() for x in kv] + FAST


def test_writes_documented_json_markdown_and_plots(workspace, tmp_path):
    assert cli.main(_args(workspace, tmp_path)) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["split"] == "test"
    assert res["frames"] == 96 and res["clips"] >= 1
    assert res["selection"]["split_frames"] == 240
    assert len(res["commit"]) >= 7 and len(res["model_sha256"]) == 64
    assert set(res["methods"]) == METHODS
    for name, row in res["methods"].items():
        assert "missing" not in row, name
        for key in METRICS:
            assert isinstance(row[key], float) and math.isfinite(row[key]), (name, key)
        assert len(row["per_joint_cm"]) == 22
        assert set(row["by_source"]) == {"synthetic-a", "synthetic-b"}
    assert res["methods"]["analytic_ik"]["hand_error_cm"] < res["methods"]["flag_zero"]["hand_error_cm"]
    assert res["ground_truth"]["jitter"] > 0 and res["ground_truth"]["jitter_frame"] == "world"
    assert res["ground_truth"]["fk_consistency_mm"] < 1e-2  # the dataset's joints are FK of its poses
    for key in ("nll", "latent", "optimisation", "visibility", "calibration"):
        assert key in res
    assert set(res["nll"]["categories"]) == {"ground_truth", "perturbed", "other_frame", "noise"}
    assert set(res["latent"]["choices"]) == {"mu_H", "zero", "sample_H", "mlp"}
    assert res["latent"]["choices"]["zero"]["cosine"] is None
    assert set(res["optimisation"]["curves"]) == {
        "pose_from_mu",
        "pose_from_zero",
        "latent_from_mu",
        "latent_from_zero",
        "pose_from_mu_no_prior",
        "pose_from_mu_prior_only",
        "pose_from_mu_region",
        "latent_from_mu_region",
    }
    assert all(len(c["mpjpe_full_cm"]) == 4 for c in res["optimisation"]["curves"].values())
    assert set(res["visibility"]) == {"both", "left_only", "right_only", "none"}
    pairs = res["paired"]["pairs"]
    assert set(pairs) == {"flag_mu - mlp_regressor", "flag_mu - flag_zero",
                          "flag_temporal_mu - temporal_regressor", "flag_temporal_planted - flag_temporal_mu"}
    for pair in pairs.values():
        a, b = res["methods"][pair["a"]], res["methods"][pair["b"]]
        for key in ("mpjpe_full_cm", "mpjpe_upper_cm", "mpjpe_lower_cm", "hand_error_cm"):
            c = pair[key]
            # The paired means are the main table's, and the interval holds their difference.
            assert c["a"] == pytest.approx(a[key], rel=1e-5) and c["b"] == pytest.approx(b[key], rel=1e-5)
            assert c["interval"][0] <= c["difference"] <= c["interval"][1]
    _check_feet(res)
    md = (tmp_path / "results.md").read_text()
    assert "| `flag_mu - mlp_regressor` |" in md and "Paired over the same frames" in md
    assert "## Feet on the ground" in md and "img/feet-planted.png" in md and "**Planted feet.**" in md
    assert (tmp_path / "img" / "feet-planted.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for heading in ("## Metrics", "## Main table", "### By source", "### Paired differences", "## Discussion",
                    "Upper body"):
        assert heading in md
    assert str(workspace) not in md and str(workspace) not in (tmp_path / "results.json").read_text()
    for png in ("optimisation", "calibration", "nll", "per_joint"):
        data = (tmp_path / "img" / f"results_{png}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"img/results_{png}.png" in md
    assert not list(tmp_path.rglob("*.tmp*"))


def _check_feet(res: dict) -> None:
    """The floor metrics of every row; the planted rows keep every sole above the floor."""
    for name, row in res["methods"].items():
        for key in ("floor_penetration_cm", "floor_below_2cm_share"):
            assert isinstance(row[key], float) and row[key] >= 0, (name, key)
        if name.endswith("_planted"):
            assert row["floor_penetration_cm"] < 1e-3 and row["floor_below_2cm_share"] == 0, name
            assert 0 <= row["contact_f1"] <= 1 and set(row["contact_f1_per_foot"]) == {"left", "right"}
        else:
            assert row["contact_f1"] is None, name
    gt = res["ground_truth"]
    assert gt["floor_penetration_cm"] < 1e-4 and gt["foot_float_cm"] >= 0


def test_planted_rows_read_a_contact_net(workspace, tmp_path):
    from flag_avatar.feet.contacts import ContactNet, save_contacts

    torch.manual_seed(0)
    save_contacts(ContactNet(), tmp_path / "contacts.pt", {"note": "random weights, for the test"})
    assert cli.main(_args(workspace, tmp_path, **{"--contacts": tmp_path / "contacts.pt"})) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    _check_feet(res)
    row = res["methods"]["flag_temporal_planted"]
    assert "contacts.pt" in row["contact_source"] and res["artifacts"]["contacts_sha256"]
    # Planting changes the legs, not the upper body, and only the planted rows read contacts.
    free = res["methods"]["flag_temporal_mu"]
    assert row["mpjpe_upper_cm"] == pytest.approx(free["mpjpe_upper_cm"], abs=0.05)


def test_missing_pieces_are_explained_not_invented(workspace, tmp_path):
    # Baselines trained against another flow; no ablation checkpoint.
    other = workspace / "other.pt"
    AffineFlow.fit(make_split(StickBody.default(), 3, 30, seed=5)).save(other)
    argv = _args(
        workspace, tmp_path, **{"--checkpoint": other, "--ablation-checkpoint": tmp_path / "none.pt"}
    )
    assert cli.main(argv) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    assert "sha256" in res["methods"]["flag_mlp_latent"]["missing"]
    assert "intermediate supervision" in res["methods"]["flag_no_intermediate_supervision"]["missing"]
    assert "mpjpe_full_cm" not in res["methods"]["flag_no_intermediate_supervision"]
    assert "mlp" not in res["latent"]["choices"]
    assert "not evaluated" in (tmp_path / "results.md").read_text()
    argv = _args(workspace, tmp_path, **{"--temporal-checkpoint": tmp_path / "none.pt",
                                         "--temporal-regressor": tmp_path / "none.pt"})
    assert cli.main(argv) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    assert "--config temporal" in res["methods"]["flag_temporal_mu"]["missing"]
    assert "baselines temporal" in res["methods"]["temporal_regressor"]["missing"]


def test_without_a_checkpoint_nothing_is_written(workspace, tmp_path, capsys):
    argv = _args(workspace, tmp_path, **{"--checkpoint": tmp_path / "absent.pt"})
    assert cli.main(argv) == 2
    assert "checkpoint not found" in capsys.readouterr().err
    assert not (tmp_path / "results.json").exists() and not (tmp_path / "results.md").exists()


def test_runs_with_the_real_flag_model_and_shipped_body(workspace, tmp_path):
    model_mod = pytest.importorskip("flag_avatar.model")
    body_path = ROOT / "public" / "models" / "body.bin"
    if not body_path.is_file():
        pytest.skip("shipped body not built")
    torch.manual_seed(0)
    model = model_mod.FlagModel(model_mod.get_config("tiny"))
    z = {
        k: torch.from_numpy(v)
        for k, v in np.load(workspace / "data" / "train.npz").items()
        if v.dtype.kind == "f"
    }
    joint_feats = torch.cat([z["joint_rot6d"], z["joints"]], dim=-1)  # the LRA's (6D, position) tokens
    model.fit_stats(z["pose"].reshape(len(z["pose"]), -1), z["obs"], z["betas"], joint_feats)
    ckpt = tmp_path / "tiny.pt"
    torch.save(model.checkpoint_payload(), ckpt)
    argv = _args(
        workspace, tmp_path, **{"--checkpoint": ckpt, "--ablation-checkpoint": ckpt, "--body": body_path}
    )
    assert cli.main(argv) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    # The tiny config trains with intermediate supervision, so as the ablation it is the "with" row.
    for name in ("flag_mu", "flag_zero", "flag_intermediate_supervision", "analytic_ik"):
        assert math.isfinite(res["methods"][name]["mpjpe_full_cm"]), name
    assert "flag_no_intermediate_supervision" not in res["methods"]
    # The synthetic data was made with the stick body, so the shipped body's FK disagrees with it.
    assert res["ground_truth"]["fk_consistency_mm"] > 1.0


def test_baselines_from_another_train_split_are_refused(workspace, tmp_path):
    data = tmp_path / "data"
    write_dataset(data, StickBody.default(), clips=6, frames=40, seed=7)
    assert cli.main(_args(workspace, tmp_path, **{"--data": data})) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    for name in ("mlp_regressor", "flag_mlp_latent", "temporal_regressor"):
        assert "different train split" in res["methods"][name]["missing"]
    assert "mpjpe_full_cm" in res["methods"]["nearest_neighbour"]


def test_report_only_rewrites_the_markdown_from_the_json(workspace, tmp_path):
    none = tmp_path / "no-companion.json"
    argv = _args(workspace, tmp_path, **{"--companion": none})
    assert cli.main(argv) == 0
    md = (tmp_path / "results.md").read_text()
    (tmp_path / "results.md").unlink()
    assert cli.main([*argv, "--report-only"]) == 0
    assert (tmp_path / "results.md").read_text() == md
    # A companion's main table is added under its title.
    companion = tmp_path / "companion.json"
    companion.write_text((tmp_path / "results.json").read_text())
    argv = _args(workspace, tmp_path, **{"--companion": companion, "--companion-title": "Second model"})
    assert cli.main([*argv, "--report-only"]) == 0
    assert "## Second model" in (tmp_path / "results.md").read_text()
    assert (
        cli.main(_args(workspace, tmp_path, **{"--out-json": tmp_path / "absent.json"}) + ["--report-only"])
        == 2
    )


def test_a_split_hash_is_of_its_arrays_not_of_the_file(tmp_path: Path) -> None:
    import time

    from flag_avatar.data.dataset import split_sha256
    from flag_avatar.paths import sha256_file

    arrays = {"pose": np.arange(12, dtype=np.float32).reshape(2, 6), "clip_id": np.array([0, 1])}
    np.savez(tmp_path / "a.npz", **arrays)
    time.sleep(2.1)  # zip entries carry their write time in 2-second steps
    np.savez(tmp_path / "b.npz", **dict(reversed(list(arrays.items()))))
    assert sha256_file(tmp_path / "a.npz") != sha256_file(tmp_path / "b.npz")
    assert split_sha256(tmp_path / "a.npz") == split_sha256(tmp_path / "b.npz")
    np.savez(tmp_path / "c.npz", pose=arrays["pose"] + 1e-6, clip_id=arrays["clip_id"])
    assert split_sha256(tmp_path / "c.npz") != split_sha256(tmp_path / "a.npz")
    # Labels derived from the frames (contacts, floor) leave the identity of the frames as it was.
    np.savez(tmp_path / "d.npz", **arrays, contacts=np.ones((2, 4), np.uint8), floor=np.zeros(2, np.float32))
    assert split_sha256(tmp_path / "d.npz") == split_sha256(tmp_path / "a.npz")


def test_device_only_rewrites_the_section_of_the_same_model_and_refuses_another(workspace, tmp_path, capsys):
    assert cli.main(_args(workspace, tmp_path)) == 0
    before = json.loads((tmp_path / "results.json").read_text())
    assert cli.main([*_args(workspace, tmp_path), "--device-only"]) == 0
    after = json.loads((tmp_path / "results.json").read_text())
    assert after["methods"] == before["methods"] and after["model_sha256"] == before["model_sha256"]
    assert "device" in after["timing_s"]
    other = _args(workspace, tmp_path, **{"--checkpoint": workspace / "ablation.pt"})
    assert cli.main([*other, "--device-only"]) == 2
    assert "another model or split" in capsys.readouterr().err
