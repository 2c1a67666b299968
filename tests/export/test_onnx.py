"""ONNX export: torch parity, self-contained files, the I/O contract, and the committed assets."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch
from flag_avatar import onnx_export as ox
from flag_avatar.model import get_config

MODELS = Path(__file__).resolve().parents[2] / "public" / "models"
CONTRACT = {
    "lra.onnx": (
        {"observation": [3, 9], "betas": [10], "hand_visible": [2]},
        {"mu": [66], "log_sigma": [66]},
    ),
    "flow_generate.onnx": (
        {"z": [66], "observation": [3, 9], "betas": [10], "hand_visible": [2]},
        {"pose": [66]},
    ),
    "flow_normalize.onnx": (
        {"pose": [66], "observation": [3, 9], "betas": [10], "hand_visible": [2]},
        {"z": [66], "logdet": []},
    ),
}


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("onnx")
    model = ox.random_init_model(get_config("tiny"), seed=1)
    paths = ox.export_all(model, out)
    return model, paths, out


def _dims(value_info: onnx.ValueInfoProto) -> list[int | str]:
    return [d.dim_param or d.dim_value for d in value_info.type.tensor_type.shape.dim]


def test_io_contract_and_self_contained(exported) -> None:
    _, paths, out = exported
    assert sorted(p.name for p in out.iterdir()) == sorted(CONTRACT)  # no .onnx.data side files
    for name, (ins, outs) in CONTRACT.items():
        proto = onnx.load(str(paths[name]), load_external_data=False)
        assert all(not t.external_data for t in proto.graph.initializer)
        assert [i.name for i in proto.graph.input] == list(ins)
        assert [o.name for o in proto.graph.output] == list(outs)
        for vi in list(proto.graph.input) + list(proto.graph.output):
            shape = ins.get(vi.name, outs.get(vi.name))
            dims = _dims(vi)
            assert isinstance(dims[0], str) and dims[1:] == shape, (name, vi.name, dims)
            assert vi.type.tensor_type.elem_type == onnx.TensorProto.FLOAT
        assert {(o.domain or "", o.version) for o in proto.opset_import} == {("", 17)}
        assert all(n.domain in ("", "ai.onnx") for n in proto.graph.node)


def test_onnxruntime_matches_torch(exported) -> None:
    model, paths, _ = exported
    worst, cases = ox.verify(model, paths)  # raises past 1e-4
    assert worst <= ox.TOLERANCE
    assert [c["case"]["batch"] for c in cases] == [1, 3, 2]
    inputs = ox.example_inputs(5, seed=4, hand_visible=[[1, 1], [0, 1], [1, 0], [0, 0], [1, 1]])
    for name, path in paths.items():
        ref = ox.torch_outputs(model, name, inputs)
        got = ox.onnx_outputs(path, inputs)
        for k in ref:
            assert got[k].shape[0] == 5
            assert ox.parity_error(got[k], ref[k]) <= 1e-4, (name, k)


def test_float16_weights_halve_the_files_and_compute_as_the_rounded_model(exported, tmp_path: Path) -> None:
    model, paths32, _ = exported
    rounded = copy.deepcopy(model)
    assert ox.round_weights_to_half(rounded) > 0
    same32 = ox.export_all(rounded, tmp_path / "f32")
    half = ox.export_all(rounded, tmp_path / "f16", half=True)
    worst, _ = ox.verify(rounded, half)  # raises past 1e-4 against the rounded torch model
    assert worst <= ox.TOLERANCE
    hands = [[1.0, 1.0], [0.0, 1.0], [1.0, 0.0], [0.0, 0.0]]
    inputs = ox.in_distribution(rounded, ox.example_inputs(4, seed=6, hand_visible=hands))
    for name, path in half.items():
        proto = onnx.load(str(path))
        large = [t for t in proto.graph.initializer if int(np.prod(t.dims)) >= ox.HALF_MIN_VALUES]
        assert large and all(t.data_type == onnx.TensorProto.FLOAT16 for t in large), name
        # Two bytes saved per stored value (less a few for each Cast node and name).
        saved = same32[name].stat().st_size - path.stat().st_size
        assert saved > 1.9 * sum(int(np.prod(t.dims)) for t in large), name
        # Lossless storage: the same numbers as the float32 export of the same (rounded) weights.
        got, ref = ox.onnx_outputs(path, inputs), ox.onnx_outputs(same32[name], inputs)
        for k in ref:
            assert np.array_equal(got[k], ref[k]), (name, k)
    # Weights float16 cannot hold exactly are left as they are: the graph never computes differently.
    proto = onnx.load(str(paths32["flow_generate.onnx"]))
    assert ox.store_half(proto) == 0


def test_fixture_and_manifest(exported, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    model, paths, out = exported
    _, cases = ox.verify(model, paths)
    monkeypatch.setattr(ox, "write_json", lambda name, payload: _write(tmp_path / name, payload))
    fixture = json.loads(ox.write_parity_fixture(cases, paths, "test-version").read_text())
    assert fixture["tolerance"] == 1e-4 and len(fixture["cases"]) == 3
    c = fixture["cases"][1]
    assert c["inputs"]["hand_visible"]["data"] == [1, 1, 0, 1, 1, 0]
    assert c["outputs"]["flow_normalize"]["logdet"]["shape"] == [3]
    (out / "body.bin").write_bytes(b"\0" * 10)
    manifest = json.loads(ox.write_manifest(out, "test-version").read_text())
    names = [f["name"] for f in manifest["files"]]
    assert names == sorted([*CONTRACT, "body.bin"])
    body = next(f for f in manifest["files"] if f["name"] == "body.bin")
    assert body["bytes"] == 10 and body["sha256"] == ox.sha256(out / "body.bin")
    assert manifest["model_version"] == "test-version" and isinstance(manifest["body_version"], str)
    assert "body_base" not in manifest
    # A second model set beside the default one lists the shared body with the relative way to it.
    second = out / "second"
    second.mkdir()
    for name in CONTRACT:
        (second / name).write_bytes((out / name).read_bytes())
    shared = json.loads(ox.write_manifest(second, "second-version", out).read_text())
    assert shared["body_base"] == "../"
    assert [f["name"] for f in shared["files"]] == names
    assert next(f for f in shared["files"] if f["name"] == "body.bin") == body
    for p in second.iterdir():
        p.unlink()
    second.rmdir()
    (out / "body.bin").unlink()
    (out / "manifest.json").unlink()


def _write(path: Path, payload: dict) -> Path:
    path.write_text(json.dumps(payload))
    return path


def _array(t: dict) -> np.ndarray:
    return np.asarray(t["data"], dtype=np.float32).reshape(t["shape"])


@pytest.mark.skipif(not (MODELS / "lra.onnx").exists(), reason="no shipped models")
def test_committed_models_match_committed_fixture(fixture_json) -> None:
    fixture = fixture_json("onnx-parity.json")
    manifest = json.loads((MODELS / "manifest.json").read_text())
    listed = {f["name"]: f for f in manifest["files"]}
    for name, digest in fixture["models"].items():
        assert ox.sha256(MODELS / name) == digest, f"{name} changed without regenerating the fixture"
        assert listed[name]["sha256"] == digest and listed[name]["bytes"] == (MODELS / name).stat().st_size
    assert fixture["model_version"] == manifest["model_version"]
    for case in fixture["cases"]:
        inputs = {k: torch.from_numpy(_array(v)) for k, v in case["inputs"].items()}
        for name in CONTRACT:
            sess = ort.InferenceSession(str(MODELS / name), providers=["CPUExecutionProvider"])
            feed = {i.name: inputs[i.name].numpy() for i in sess.get_inputs()}
            got = dict(zip([o.name for o in sess.get_outputs()], sess.run(None, feed), strict=True))
            for k, ref in case["outputs"][name.removesuffix(".onnx")].items():
                assert ox.parity_error(got[k], _array(ref)) <= fixture["tolerance"], (case["name"], name, k)
