"""The web library's tracking history and window builder (web/src/temporal/tracking-history.ts and
window.ts) in Python: the reference its golden vectors come from, and what tests/export/test_model_stream.py
checks against training's windows (to_current_frame + fill_missing + fill_visibility in .temporal).

    python -m flag_avatar.model.stream      # writes tests/fixtures/temporal-window.json

A stream is a list of (time in ms, packed world frame) samples. A packed frame is the library's
(web/src/input.ts): per device (head, left wrist, right wrist) 13 numbers [tracked, x, y, z, r00 .. r22]
with the 3x3 rotation row-major, an untracked hand all zeros. For the newest sample at time `now`, slot
k of a window of T slots at `rate` Hz is the time now - (T-1-k)/rate; it takes the element-wise linear
blend of the two samples around it (exactly a sample at its time), its rows expressed in the newest
frame's canonical frame. Slots older than the oldest sample hold it and are invalid.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from flag_avatar import rotations as R
from flag_avatar.data.motion import head_yaw
from flag_avatar.fixtures import write_json

from .temporal import yaw_matrix

DEVICE_STRIDE = 13
FRAME_STRIDE = 3 * DEVICE_STRIDE
# Shared with tracking-history.ts / window.ts: the same numbers give the same windows.
TIME_EPSILON_MS = 1e-6
MAX_HISTORY_SAMPLES = 4096
TRACKED_THRESHOLD = 1.0 - 1e-6  # fill_visibility's
# The library's defaults (SMOOTHING_DEFAULTS in web/src/smoothing/pose-smoother.ts).
MAX_GAP_S = 0.5
TELEPORT_M = 0.5
# The shipped temporal model's window (public/models/temporal/manifest.json).
WINDOW = 30
RATE = 30.0

Sample = tuple[float, np.ndarray]


def canonical_frame(frame: np.ndarray) -> tuple[float, np.ndarray]:
    """yaw and origin (head x, 0, head z) of a packed frame: web/src/canonical.ts, motion.head_yaw."""
    yaw = float(head_yaw(frame[4:13].reshape(3, 3)))
    return yaw, np.array([frame[1], 0.0, frame[3]])


def slot_rows(a: np.ndarray, c: np.ndarray, w: float, yaw: float,
              origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The packed frame lerp(a, c, w) in the canonical frame (yaw, origin): (3,9) rows, (2,) hand flags.
    Rows are [first two columns of Ry(-yaw) R, Ry(-yaw) (p - origin)]; untracked hands are zero."""
    blend = a if w == 0 else a + w * (c - a)
    back = yaw_matrix(torch.tensor(-yaw, dtype=torch.float64)).numpy()
    rows = np.zeros((3, 9))
    visible = np.zeros(2)
    for d in range(3):
        b = d * DEVICE_STRIDE
        tracked = d == 0 or blend[b] > TRACKED_THRESHOLD
        if d > 0:
            visible[d - 1] = 1.0 if tracked else 0.0
        if not tracked:
            continue
        rot = back @ blend[b + 4:b + 13].reshape(3, 3)
        rows[d] = np.concatenate([rot[:, 0], rot[:, 1], back @ (blend[b + 1:b + 4] - origin)])
    return rows, visible


def build_window(samples: Sequence[Sample], now_ms: float, window: int = WINDOW,
                 rate: float = RATE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T,3,9) window, (T,2) window_visible, (T,) window_valid of the sample at `now_ms` (the newest)."""
    if not samples or abs(samples[-1][0] - now_ms) > TIME_EPSILON_MS:
        raise ValueError("now_ms: the window is the newest sample's; pass its time")
    times = [t for t, _ in samples]
    frames = [np.asarray(f, dtype=np.float64) for _, f in samples]
    yaw, origin = canonical_frame(frames[-1])
    step = 1000.0 / rate
    out = np.zeros((window, 3, 9))
    vis = np.zeros((window, 2))
    valid = np.zeros(window)
    newest, i = len(samples) - 1, 0
    for k in range(window):
        ts = now_ms - (window - 1 - k) * step
        while i < newest and times[i + 1] <= ts + TIME_EPSILON_MS:
            i += 1
        # Before the history the oldest sample is held (invalid); on a sample, that sample; else a blend.
        before = times[i] > ts + TIME_EPSILON_MS
        on_sample = before or times[i] >= ts - TIME_EPSILON_MS or i == newest
        nxt, w = (i, 0.0) if on_sample else (i + 1, (ts - times[i]) / (times[i + 1] - times[i]))
        out[k], vis[k] = slot_rows(frames[i], frames[nxt], w, yaw, origin)
        valid[k] = 0.0 if before else 1.0
    return out, vis, valid


@dataclass
class TrackingHistory:
    """A solve() stream's history: restarts on a gap, a teleport, time going backwards or reset(); a
    sample at the newest one's time replaces it; only the samples the window needs are kept."""

    window: int = WINDOW
    rate: float = RATE
    max_gap_s: float = MAX_GAP_S
    teleport_m: float = TELEPORT_M
    samples: list[Sample] = field(default_factory=list)
    reset_pending: bool = False

    def reset(self) -> None:
        self.samples = []
        self.reset_pending = True

    def _restart(self, time_ms: float, frame: np.ndarray) -> str | None:
        if not self.samples:
            return "reset" if self.reset_pending else "first"
        last_t, last = self.samples[-1]
        dt = time_ms - last_t
        if dt < -TIME_EPSILON_MS:
            return "time"
        if dt > self.max_gap_s * 1000.0:
            return "gap"
        if float(np.linalg.norm(frame[1:4] - last[1:4])) > self.teleport_m:
            return "teleport"
        return None

    def push(self, time_ms: float, frame: np.ndarray) -> str | None:
        frame = np.asarray(frame, dtype=np.float64)
        restart = self._restart(time_ms, frame)
        self.reset_pending = False
        if restart is not None:
            self.samples = []
        elif abs(time_ms - self.samples[-1][0]) <= TIME_EPSILON_MS:
            self.samples.pop()
        self.samples.append((time_ms, frame))
        first = time_ms - (self.window - 1) * (1000.0 / self.rate)
        while len(self.samples) > 1 and (self.samples[1][0] <= first + TIME_EPSILON_MS
                                         or len(self.samples) > MAX_HISTORY_SAMPLES):
            self.samples.pop(0)
        return restart

    def current(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return build_window(self.samples, self.samples[-1][0], self.window, self.rate)


def cold_window(frame: np.ndarray, window: int = WINDOW) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A frame without history (the library's batch calls): itself in every slot, only the last valid."""
    return build_window([(0.0, np.asarray(frame, dtype=np.float64))], 0.0, window, 1.0)


# -- golden vectors ----------------------------------------------------------------------------------
def _rot(axis_angle: list[float]) -> np.ndarray:
    return R.axis_angle_to_matrix(torch.tensor(axis_angle, dtype=torch.float64)).numpy()


def _ry(yaw: float) -> np.ndarray:
    return yaw_matrix(torch.tensor(yaw, dtype=torch.float64)).numpy()


def synthetic_frame(t: float, phase: float = 0.0, left: bool = True, right: bool = True) -> np.ndarray:
    """A packed world frame at t seconds of a person walking and turning, head bobbing and tilting,
    hands moving in front: smooth, so interpolation errors stay small but not zero."""
    yaw = 0.8 * t + 0.5 * np.sin(1.3 * t + phase)
    head_p = np.array([0.3 + 0.4 * np.sin(0.7 * t + phase), 1.6 + 0.03 * np.sin(5.0 * t), -0.5 + 0.3 * t])
    head_r = _ry(yaw) @ _rot([0.2 * np.sin(2.0 * t), 0.0, 0.1 * np.sin(3.0 * t + phase)])
    out = np.zeros(FRAME_STRIDE)
    out[0], out[1:4], out[4:13] = 1.0, head_p, head_r.reshape(-1)
    for d, (side, on) in enumerate([(1.0, left), (-1.0, right)], start=1):
        if not on:
            continue
        local = np.array([0.25 * side + 0.05 * np.sin(4.0 * t), -0.45 + 0.1 * np.sin(4.0 * t + side),
                          0.3 + 0.1 * np.cos(3.0 * t)])
        b = d * DEVICE_STRIDE
        out[b] = 1.0
        out[b + 1:b + 4] = head_p + _ry(yaw) @ local
        rot = _ry(yaw) @ _rot([0.3 * np.sin(2.5 * t + side), side * 1.2, 0.4 * np.cos(1.7 * t)])
        out[b + 4:b + 13] = rot.reshape(-1)
    return out


def _walk(i: int, t: float) -> np.ndarray:
    return synthetic_frame(t)


def _stream(times_ms: Sequence[float], frame_at: Callable[[int, float], np.ndarray] = _walk) -> list[Sample]:
    # Inputs rounded as the fixture stores them, so both sides start from the same numbers.
    return [(float(t), np.round(frame_at(i, t / 1000.0), 6)) for i, t in enumerate(times_ms)]


def _at(hz: float, n: int) -> list[float]:
    return [i * 1000.0 / hz for i in range(n)]


def fixture_streams() -> list[dict]:
    g = np.random.default_rng(0)
    at = _at

    dropped = [t for i, t in enumerate(at(30, 50)) if i not in {5, 6, 7, 20, 33, 34}]
    dropped = [t + (float(g.uniform(-2.0, 2.0)) if i % 4 == 1 else 0.0) for i, t in enumerate(dropped)]

    def hand_lost(i: int, t: float) -> np.ndarray:
        return synthetic_frame(t, left=not 40 <= i < 56, right=i < 70)

    gap = at(30, 30) + [29 * 1000.0 / 30 + 800.0 + i * 1000.0 / 30 for i in range(10)]
    resets = at(30, 30)
    resets[20:] = [t - 120.0 for t in resets[20:]]  # time goes backwards at 20
    resets[25] = resets[24]  # the same tracking frame solved twice

    def teleport(i: int, t: float) -> np.ndarray:
        f = synthetic_frame(t)
        if i >= 10:  # the user teleports 1 m at frame 10
            for d in range(3):
                if f[d * DEVICE_STRIDE] > 0:
                    f[d * DEVICE_STRIDE + 1] += 1.0
        return f

    return [
        {"name": "rate_90hz", "samples": _stream(at(90, 100)), "checks": [45, 99]},
        {"name": "rate_15hz", "samples": _stream(at(15, 20)), "checks": [5, 19]},
        {"name": "dropped_30hz", "samples": _stream(dropped), "checks": [5, 17, 43]},
        {"name": "hand_lost_72hz", "samples": _stream(at(72, 90), hand_lost), "checks": [57, 75]},
        {"name": "cold_start_3", "samples": _stream(at(30, 3)), "checks": [0, 1, 2]},
        {"name": "reset_by_gap", "samples": _stream(gap), "checks": [29, 30, 39]},
        {"name": "teleport_time_repeat", "samples": _stream(resets, teleport), "checks": [10, 25, 29]},
    ]


def _flat(a: np.ndarray, decimals: int = 7) -> list[float]:
    return [float(x) for x in np.round(a.reshape(-1), decimals)]


def stream_vectors() -> dict:
    streams = []
    for s in fixture_streams():
        h = TrackingHistory()
        restarts, buffered, checks = [], [], []
        for step, (t, frame) in enumerate(s["samples"]):
            restarts.append(h.push(t, frame))
            buffered.append(len(h.samples))
            if step in s["checks"]:
                win, vis, valid = h.current()
                checks.append({"step": step, "window": _flat(win), "window_visible": _flat(vis),
                               "window_valid": _flat(valid)})
        streams.append({
            "name": s["name"],
            "times_ms": [t for t, _ in s["samples"]],
            "frames": [[float(x) for x in f] for _, f in s["samples"]],
            "restart": restarts,
            "buffered": buffered,
            "checks": checks,
        })
    return {
        "about": "tracking history and window builder (web/src/temporal, flag_avatar.model.stream); "
        "regenerate with python -m flag_avatar.model.stream",
        "window": WINDOW,
        "rate": RATE,
        "max_gap_s": MAX_GAP_S,
        "teleport_m": TELEPORT_M,
        "streams": streams,
    }


def main() -> None:
    print(f"wrote {write_json('temporal-window.json', stream_vectors()).name}")


if __name__ == "__main__":
    main()
