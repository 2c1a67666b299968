"""The library's device conventions, mirrored (web/src/input/tracking-input.ts, web/src/devices): the
'webxr' convention's device-to-joint rotations, the grip geometry of the controller profiles and the
default viewer-to-head-joint offset. tests/fixtures/device.json holds them for the TypeScript suite."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Joint frame in device coordinates (R_joint = R_device @ W): tracking-input.ts's WEBXR_ROTATIONS.
WEBXR_ROTATIONS = {
    "head": np.array([[-1.0, 0, 0], [0, 1, 0], [0, 0, -1]]),
    "left": np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]),
    "right": np.array([[0.0, 0, -1], [0, 1, 0], [1, 0, 0]]),
}


@dataclass(frozen=True)
class GripGeometry:
    """profiles.ts's GripGeometry: the forearm line's tilt from the ideal grip about grip +X (degrees),
    the wrist behind the fist centre (m)."""

    tilt_degrees: float
    wrist_distance: float


GRIP_GEOMETRY = {
    "oculus-touch-v3": GripGeometry(45.0, 0.07),
    "meta-quest-touch-plus": GripGeometry(45.0, 0.07),
    "htc-vive": GripGeometry(15.0, 0.08),
    "valve-index": GripGeometry(0.0, 0.07),
    "generic-trigger-squeeze": GripGeometry(0.0, 0.07),
}
# Wrist axes in ideal grip coordinates (columns = wrist X, Y, Z): profiles.ts's IDEAL.
_IDEAL = {"right": np.array([[0.0, 1, 0], [0, 0, 1], [1, 0, 0]]),
          "left": np.array([[0.0, -1, 0], [0, 0, 1], [-1, 0, 0]])}


def grip_offset(geometry: GripGeometry, hand: str) -> tuple[np.ndarray, np.ndarray]:
    """profiles.ts's gripOffset: the wrist joint space in grip coordinates, (rotation (3,3), position (3,));
    wrist = grip * offset."""
    a = math.radians(geometry.tilt_degrees)
    c, s, d = math.cos(a), math.sin(a), geometry.wrist_distance
    tilt = np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])
    return tilt @ _IDEAL[hand], np.array([0.0, c * d, s * d])


# The viewer-to-head-joint offset of the shipped body at betas 0, in viewer coordinates (WebXR: -z
# forward, +y up): the head joint is below and behind the eyes. devices/viewer.ts's VIEWER_TO_HEAD; it
# scales with the standing height over the body's (VIEWER_REFERENCE_HEIGHT).
VIEWER_TO_HEAD = np.array([0.0, -0.0411, 0.0812])
VIEWER_REFERENCE_HEIGHT = 1.6972


# How much higher than the shipped body's rest pose has them the training bodies hold their eyes while they
# stand straight: the median over a build's train clips of the standing viewer height less the rest eyes of
# the true body, m at VIEWER_REFERENCE_HEIGHT, scaled with the height like VIEWER_TO_HEAD (`python -m
# flag_avatar.device standing-rise [--data .cache/dataset-commercial]`). It differs by source (the Bandai
# bodies +3.3 cm, HDM05 -2.0): the build of all sources, and the commercial-use one without Bandai.
# devices/height-calibration.ts's STANDING_EYE_RISES.
STANDING_EYE_RISES = {"default": 0.0313, "commercial": -0.0215}
STANDING_EYE_RISE = STANDING_EYE_RISES["default"]

# How far the two measurements of the body calibration miss, m (normal errors): the height from the standing
# viewer and the arm span from a held T-pose (`python -m flag_avatar.device calibration-errors [--data
# .cache/dataset-commercial --standing-eye-rise -0.0215]`, robust spreads over a build's train clips). The
# height's differs by build as the rise does. devices/arm-span-calibration.ts's HEIGHT_SIGMAS, ARM_SPAN_SIGMA.
HEIGHT_SIGMAS = {"default": 0.019, "commercial": 0.054}
HEIGHT_SIGMA = HEIGHT_SIGMAS["default"]
ARM_SPAN_SIGMA = 0.024


def viewer_to_head(height: float | None = None) -> np.ndarray:
    """The library's default viewer-to-head-joint offset (3,) for a standing height (m; None: the body's)."""
    return VIEWER_TO_HEAD * (1.0 if height is None else height / VIEWER_REFERENCE_HEIGHT)
