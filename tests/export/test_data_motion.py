"""Resampling, calibration-pose trimming, canonical frame pieces, splits and the dataset schema."""

import numpy as np
import pytest
import torch
from flag_avatar.data.dataset import (
    DatasetError,
    frames_to_arrays,
    load_split,
    save_npz,
    validate,
)
from flag_avatar.data.motion import (
    Frames,
    head_yaw,
    resample,
    slerp,
    trim_tpose,
    yaw_rotation,
)
from flag_avatar.data.splits import (
    BANDAI_STYLE,
    CMU_SUBJECT,
    DANCE_FOLDER,
    HDM05_ACTOR,
    REACTIDLE_CLIP,
    SPLITS,
    SplitError,
    assign,
    group_of,
    load_splits,
    source_of,
    subject_of,
    write_splits,
)
from scipy.spatial.transform import Rotation


def spin(fps: float, seconds: float, rate: float = 1.3):
    """A joint turning at constant speed about a fixed axis: slerp is exact on it."""
    t = np.arange(round(seconds * fps) + 1) / fps
    axis = np.array([0.3, 0.9, -0.2]) / np.linalg.norm([0.3, 0.9, -0.2])
    rot = Rotation.from_rotvec(np.outer(rate * t, axis)).as_matrix()
    return t, np.repeat(rot[:, None], 22, axis=1), np.stack([t, 2 * t, np.zeros_like(t)], axis=1), axis


@pytest.mark.parametrize("fps", [24.0, 60.0, 120.0, 30.0])
def test_resampling_to_30_fps_is_exact_on_constant_speed(fps):
    _, rot, trans, axis = spin(fps, 2.0)
    r, tr, k = resample(rot, trans, fps)
    np.testing.assert_array_equal(k, np.arange(61))
    want = Rotation.from_rotvec(np.outer(1.3 * k / 30.0, axis)).as_matrix()
    np.testing.assert_allclose(r[:, 5], want, atol=1e-9)
    np.testing.assert_allclose(tr[:, 0], k / 30.0, atol=1e-9)


def test_resampling_keeps_the_clock_of_trimmed_clips():
    _, rot, trans, _ = spin(60.0, 2.0)
    _, tr, k = resample(rot[7:], trans[7:], 60.0, start_frame=7)
    assert k[0] == 4 and k[-1] == 60  # 7/60 s -> first 30 fps frame at 4/30 s
    np.testing.assert_allclose(tr[:, 0], k / 30.0, atol=1e-9)


def test_slerp_takes_the_short_way_and_hits_the_ends():
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    q1 = -Rotation.from_rotvec([0, 0, 0.5]).as_quat()  # same rotation, other hemisphere
    mid = slerp(q0, q1, np.array(0.5))
    np.testing.assert_allclose(Rotation.from_quat(mid).as_rotvec(), [0, 0, 0.25], atol=1e-12)
    np.testing.assert_allclose(np.abs(slerp(q0, q1, np.array(1.0))), np.abs(q1), atol=1e-12)


def test_trim_drops_only_leading_and_trailing_calibration_poses():
    flags = np.array([1, 1, 0, 0, 1, 0, 1, 1], dtype=bool)
    assert trim_tpose(flags) == slice(2, 6)
    assert trim_tpose(np.zeros(3, dtype=bool)) == slice(0, 3)
    assert trim_tpose(np.ones(3, dtype=bool)) == slice(0, 0)


def test_head_yaw_inverts_yaw_rotation_even_looking_down():
    yaw = np.linspace(-3.0, 3.0, 13)
    down = Rotation.from_euler("x", 80, degrees=True).as_matrix()  # nodding down (+X turns +Z to -Y)
    for base in (np.eye(3), down):
        G = yaw_rotation(yaw) @ base
        np.testing.assert_allclose(head_yaw(G), yaw, atol=1e-9)


def test_splits_hold_out_whole_groups_and_are_disjoint():
    splits = load_splits()
    by_split = {s: {c for c, v in splits.items() if v == s} for s in SPLITS}
    assert sum(len(v) for v in by_split.values()) == len(splits)  # each clip exactly once
    for s in SPLITS:
        for o in SPLITS:
            if s < o:
                assert not ({group_of(c) for c in by_split[s]} & {group_of(c) for c in by_split[o]})
    held = {"bandai": BANDAI_STYLE, "cmu": CMU_SUBJECT, "reactidle": REACTIDLE_CLIP, "hdm05": HDM05_ACTOR,
            "cmu-dance": DANCE_FOLDER}
    for source, table in held.items():
        for split in ("val", "test"):
            groups = {group_of(c) for c in by_split[split] if source_of(c) == source}
            assert groups == {f"{source}:{g}" for g in table[split]}, (source, split)
    # The test groups of the first three sources are those results were reported on before the
    # new sources came: they must stay in test.
    assert {"bandai:feminine", "cmu:002", "reactidle:013", "reactidle:014"} <= {
        group_of(c) for c in by_split["test"]
    }
    assert all(assign(c) == s for c, s in splits.items())
    assert len(splits) == 61 + 2902 + 12 + 232 + 43
    assert {source_of(c) for c in splits} == set(held)


def test_split_lists_round_trip_and_reject_duplicates(tmp_path):
    names = ["cmu/001/001_01", "cmu/002/002_01", "reactidle-acted/013_acted",
             "bandai-namco-2/data/dataset-2_walk_masculine_001"]
    assert write_splits(names, tmp_path) == {"train": 1, "val": 1, "test": 2}
    assert load_splits(tmp_path)["cmu/002/002_01"] == "test"
    (tmp_path / "val.txt").write_text("cmu/001/001_01\n")
    with pytest.raises(SplitError, match=r"val\.txt:1: 'cmu/001/001_01' is already in split 'train'"):
        load_splits(tmp_path)
    with pytest.raises(SplitError, match="matches no known source"):
        assign("elsewhere/clip")
    hdm = ["hdm05/bd/HDM_bd_squat1Reps_001_120", "hdm05/dg/HDM_dg_squat1Reps_001_120",
           "hdm05/mm/HDM_mm_squat1Reps_001_120"]
    dance = ["cmu-dance/indian/04", "cmu-dance/martial/03", "cmu-dance/salsa/01"]
    assert [assign(c) for c in hdm] == [assign(c) for c in dance] == ["test", "val", "train"]
    assert subject_of(hdm[0]) == "hdm05:bd" and subject_of(dance[2]) == "cmu-dance:salsa"
    assert subject_of("bandai-namco-2/data/dataset-2_walk_masculine_001") == "bandai"
    with pytest.raises(SplitError):
        assign("hdm05/bd/HDM_mm_squat1Reps_001_120")  # actor folder and file name disagree


def _frames(n: int) -> Frames:
    z = np.zeros
    return Frames(
        pose=z((n, 22, 3)),
        trans=z((n, 3)),
        betas=z((n, 10)),
        obs=z((n, 3, 9)),
        joints=z((n, 22, 3)),
        joint_rot6d=z((n, 22, 6)),
        frame=np.arange(n),
        yaw=z(n),
        origin=z((n, 3)),
    )


def test_dataset_schema_round_trip_and_errors(tmp_path):
    arrays = frames_to_arrays(["a", "b"], ["cmu", "bandai"], [_frames(3), _frames(2)])
    assert arrays["clip_id"].tolist() == [0, 0, 0, 1, 1] and arrays["source"].tolist() == [0, 0, 0, 1, 1]
    assert arrays["pose"].dtype == np.float32 and arrays["frame"].dtype == np.int32
    save_npz(tmp_path / "val.npz", arrays)
    back = load_split("val", tmp_path)
    assert back["clip_names"].tolist() == ["a", "b"]
    bad = dict(arrays, obs=arrays["obs"][:, :2])
    with pytest.raises(DatasetError, match="obs: shape"):
        validate(bad, "x.npz")
    with pytest.raises(DatasetError, match="joints: dtype float64"):
        validate(dict(arrays, joints=arrays["joints"].astype(np.float64)), "x.npz")
    with pytest.raises(FileNotFoundError, match="flag_avatar.data build"):
        load_split("test", tmp_path)
    assert torch.from_numpy(back["obs"]).shape == (5, 3, 9)


def test_tpose_frames_need_both_arms_straight_out():
    from flag_avatar.data.motion import tpose_frames

    rest = np.zeros((22, 3))
    rest[[16, 18, 20], 0] = [0.2, 0.45, 0.7]
    rest[[17, 19, 21], 0] = [-0.2, -0.45, -0.7]
    joints = np.repeat(rest[None], 3, axis=0)
    joints[1, 20] = [0.45, -0.25, 0.0]  # left forearm hanging down
    joints[2] = joints[0] @ Rotation.from_euler("y", 70, degrees=True).as_matrix().T  # turned whole body
    G = np.tile(np.eye(3), (3, 22, 1, 1))
    G[2] = Rotation.from_euler("y", 70, degrees=True).as_matrix()
    assert tpose_frames(joints, G).tolist() == [True, False, True]
