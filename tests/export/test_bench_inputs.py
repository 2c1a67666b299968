import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
from native import consecutive_window  # noqa: E402


def test_bench_window_is_consecutive_frames_of_one_clip() -> None:
    clip = np.array([0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 2, 2, 2])
    frame = np.array([0, 1, 2, 3, 0, 1, 2, 3, 4, 5, 0, 1, 3])  # clip 2 skips a frame
    seen = set()
    for seed in range(40):
        idx = consecutive_window(clip, frame, 4, seed)
        assert len(idx) == 4 and len(set(clip[idx])) == 1
        assert (np.diff(frame[idx]) == 1).all()
        seen.add(int(idx[0]))
    assert seen == {0, 4, 5, 6}  # every window that fits, and only those
    # Nothing that long: the longest run.
    assert consecutive_window(clip, frame, 9, 0).tolist() == [4, 5, 6, 7, 8, 9]
