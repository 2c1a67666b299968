"""Golden vectors of the device conventions, shared with the TypeScript suite (tests/fixtures/device.json):
the default viewer offset against the shipped body's eyes, the grip offsets, the height calibration and the
betas of a height and an arm span.

    python -m flag_avatar.device.fixtures
"""

from __future__ import annotations

import numpy as np
import torch

from flag_avatar.body.model import BodyModel
from flag_avatar.device.calibration import (
    arm_spans,
    betas_for_height,
    betas_for_height_and_span,
    height_for_viewer,
    height_mapping,
    heights_of,
)
from flag_avatar.device.eyes import eye_offsets
from flag_avatar.device.xr import (
    ARM_SPAN_SIGMA,
    GRIP_GEOMETRY,
    HEIGHT_SIGMA,
    HEIGHT_SIGMAS,
    STANDING_EYE_RISE,
    STANDING_EYE_RISES,
    VIEWER_REFERENCE_HEIGHT,
    VIEWER_TO_HEAD,
    WEBXR_ROTATIONS,
    grip_offset,
)
from flag_avatar.fixtures import write_json
from flag_avatar.paths import ROOT

BODY = ROOT / "public" / "models" / "body.bin"


def device_vectors(body: BodyModel) -> dict:
    h0, coef = height_mapping(body)
    bodies = []
    for b0 in (-2.0, -1.0, 0.0, 1.0, 2.0):
        betas = torch.zeros(1, 10, dtype=torch.float64)
        betas[0, 0] = b0
        eyes = eye_offsets(body, betas)[0].numpy()
        bodies.append({"betas": betas[0].tolist(), "height": h0 + float(coef[0]) * b0,
                       "viewer_to_head": (WEBXR_ROTATIONS["head"] @ -eyes).tolist()})
    grips = {name: {hand: {"rotation": grip_offset(g, hand)[0].reshape(-1).tolist(),
                           "position": grip_offset(g, hand)[1].tolist()} for hand in ("left", "right")}
             for name, g in GRIP_GEOMETRY.items()}
    calibration = []
    for viewer_y, shape, rise in ((1.45, None, None), (1.62, None, None), (1.78, [0.5, -0.3], None),
                                  (0.8, None, None), (2.6, None, None),
                                  (1.62, None, STANDING_EYE_RISES["commercial"])):
        given = None if shape is None else np.array(shape)
        h = height_for_viewer(body, viewer_y, given, rise=STANDING_EYE_RISE if rise is None else rise)
        calibration.append({"viewer_y": viewer_y, "shape": shape, "standing_eye_rise": rise, "height": h,
                            "betas": betas_for_height(body, h, given).tolist()})
    spans = [{"height": h, "arm_span": a, "height_sigma": sh, "arm_span_sigma": sa,
              "betas": (b := betas_for_height_and_span(body, h, a, sh, sa)).tolist(),
              "body_height": float(heights_of(body, b[None])[0]),
              "body_arm_span": float(arm_spans(body, b)[0])}
             for h, a, sh, sa in ((1.70, 1.33, HEIGHT_SIGMA, ARM_SPAN_SIGMA),
                                  (1.62, 1.66, HEIGHT_SIGMA, ARM_SPAN_SIGMA), (1.88, 1.80, 0.05, 0.01),
                                  (1.55, 1.20, 1e-4, 1e-4), (2.4, 2.6, 0.01, 0.01))]
    return {"about": "python -m flag_avatar.device.fixtures; read by tests/unit/device-golden.test.ts",
            "height_sigma": HEIGHT_SIGMA, "height_sigmas": HEIGHT_SIGMAS, "arm_span_sigma": ARM_SPAN_SIGMA,
            "arm_spans": spans,
            "rest_arm_spans": [float(v) for v in arm_spans(body, np.array([r["betas"] for r in bodies]))],
            "viewer_to_head": VIEWER_TO_HEAD.tolist(), "reference_height": VIEWER_REFERENCE_HEIGHT,
            "standing_eye_rises": STANDING_EYE_RISES,
            "bodies": bodies, "grips": grips, "calibration": calibration}


def main() -> None:
    print(write_json("device.json", device_vectors(BodyModel.load(BODY))))


if __name__ == "__main__":
    main()
