"""Body calibration, mirrored from the library (web/src/devices/height-calibration.ts and
arm-span-calibration.ts): the standing height whose eyes, standing straight, sit at the viewer's standing
height, and the betas of that height (betas[0] from the body's linear height mapping, the others as given);
or the betas of a height and a T-pose arm span together."""

from __future__ import annotations

import numpy as np
import torch

from flag_avatar.body.model import BodyModel
from flag_avatar.body.skeleton import HEAD, LEFT_WRIST, NUM_BETAS, RIGHT_WRIST
from flag_avatar.device.xr import (
    ARM_SPAN_SIGMA,
    HEIGHT_SIGMA,
    STANDING_EYE_RISE,
    VIEWER_REFERENCE_HEIGHT,
    viewer_to_head,
)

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


def arm_spans(body: BodyModel, betas: np.ndarray) -> np.ndarray:
    """(N,) rest-pose (T-pose) distances between the wrist joints of (N,10) betas, m."""
    b = torch.as_tensor(np.asarray(betas, dtype=np.float32).reshape(-1, NUM_BETAS))
    j = body.rest_joints(b).double()
    return (j[:, LEFT_WRIST] - j[:, RIGHT_WRIST]).norm(dim=-1).numpy()


def betas_for_height_and_span(body: BodyModel, height: float, span: float, height_sigma: float = HEIGHT_SIGMA,
                              span_sigma: float = ARM_SPAN_SIGMA) -> np.ndarray:
    """(10,) betas of two noisy measurements, a standing height and a T-pose arm span (m): the most likely
    body under the shape space's unit normal prior with the measurements' normal errors of `height_sigma`
    and `span_sigma`. Heights are linear in the betas and the span nearly so: a few Gauss-Newton steps,
    each a rank-2 update of the prior (Woodbury). Within +-3, like betas_for_height."""
    h0, coef = height_mapping(body)
    rest = body.rest_joints(torch.eye(NUM_BETAS + 1, NUM_BETAS)[[NUM_BETAS, *range(NUM_BETAS)]])
    d = (rest[:, LEFT_WRIST] - rest[:, RIGHT_WRIST]).double().numpy()
    d0, m = d[0], (d[1:] - d[0]).T  # the wrists' difference at betas b: d0 + m @ b, (3,) and (3,10)
    b = np.zeros(NUM_BETAS)
    for _ in range(4):
        diff = d0 + m @ b
        s = float(np.linalg.norm(diff))
        g = m.T @ (diff / s)  # the span's gradient at b
        u = np.stack([coef / height_sigma, g / span_sigma], 1)  # (10,2)
        r = np.array([(height - h0) / height_sigma, (span - s + g @ b) / span_sigma])
        y = u @ r
        b = y - u @ np.linalg.solve(np.eye(2) + u.T @ u, u.T @ y)
    return np.clip(b, -MAX_HEIGHT_BETA, MAX_HEIGHT_BETA)
