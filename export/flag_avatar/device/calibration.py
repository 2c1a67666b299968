"""Height calibration, mirrored from the library (web/src/devices/height-calibration.ts): the standing
height whose eyes, standing straight, sit at the viewer's standing height, and the betas of that height
(betas[0] from the body's linear height mapping, the others as given)."""

from __future__ import annotations

import numpy as np
import torch

from flag_avatar.body.model import BodyModel
from flag_avatar.body.skeleton import HEAD, NUM_BETAS
from flag_avatar.device.xr import STANDING_EYE_RISE, VIEWER_REFERENCE_HEIGHT, viewer_to_head

MAX_HEIGHT_BETA = 3.0  # the solver flags |beta| > 3 as out of distribution


def height_mapping(body: BodyModel) -> tuple[float, np.ndarray]:
    """(h0, coef (10,)): height = h0 + coef . betas, from the body file's header."""
    m = body.header.get("shape_space", {}).get("height")
    if not m:
        raise ValueError("the body file has no height mapping (shape_space.height)")
    return float(m["h0"]), np.asarray(m["coef"], dtype=np.float64)


def heights_of(body: BodyModel, betas: np.ndarray) -> np.ndarray:
    """(N,) standing heights of (N,10) betas through the body's linear height mapping."""
    h0, coef = height_mapping(body)
    return h0 + np.asarray(betas, dtype=np.float64) @ coef


def betas_for_height(body: BodyModel, height: float, shape: np.ndarray | None = None) -> np.ndarray:
    """(10,) betas of a standing height: betas[1:] start with `shape` (the rest 0), betas[0] solved, within
    +-3."""
    h0, coef = height_mapping(body)
    betas = np.zeros(NUM_BETAS)
    if shape is not None:
        given = np.asarray(shape, dtype=np.float64)[: NUM_BETAS - 1]
        betas[1 : 1 + len(given)] = given
    rest = h0 + float(coef[1:] @ betas[1:])
    betas[0] = np.clip((height - rest) / coef[0], -MAX_HEIGHT_BETA, MAX_HEIGHT_BETA)
    return betas


def height_range(body: BodyModel) -> tuple[float, float]:
    h0, coef = height_mapping(body)
    return h0 - MAX_HEIGHT_BETA * abs(coef[0]), h0 + MAX_HEIGHT_BETA * abs(coef[0])


def rest_eyes(body: BodyModel, betas: np.ndarray, height: float) -> float:
    """Height above the floor of the rest pose's eye point (the head joint plus the default viewer offset
    for `height`) of a body of (10,) betas."""
    b = torch.as_tensor(np.asarray(betas), dtype=torch.float32)[None]
    return float(body.rest_joints(b)[0, HEAD, 1]) - float(viewer_to_head(height)[1])


def height_for_viewer(body: BodyModel, viewer_y: float, shape: np.ndarray | None = None,
                      rise: float = STANDING_EYE_RISE) -> float:
    """The standing height whose eyes (the rest eye point raised by `rise` scaled with the height: where a
    person standing straight holds them) are at `viewer_y` above the floor, within the range the betas
    reach; bisection (rest joints are linear)."""
    def eyes(h: float) -> float:
        return rest_eyes(body, betas_for_height(body, h, shape), h) + rise * h / VIEWER_REFERENCE_HEIGHT

    lo, hi = height_range(body)
    if viewer_y <= eyes(lo):
        return lo
    if viewer_y >= eyes(hi):
        return hi
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if eyes(mid) < viewer_y else (lo, mid)
    return 0.5 * (lo + hi)
