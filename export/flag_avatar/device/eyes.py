"""The eye midpoint on the shipped body's mesh, where WebXR puts the viewer.

The eye region is a fixed rule on the rest mesh: the vertices skinned mostly to the head (weight > 0.5),
between 2 and 4.5 cm either side of the midline, 2 to 6.5 cm above the nose tip (the head's front-most
midline vertex) and within 4 cm of its depth: the eyelids and eyes of both sides, whose centroid sits
at the eyes' height on the midline. The viewer is EYE_DEPTH behind that surface, at the eyes' centres
of projection. As rest vertices and joints are linear in the betas, so is the offset."""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from flag_avatar.body.model import BodyModel
from flag_avatar.body.skeleton import HEAD

EYE_DEPTH = 0.01  # m behind the eye region's surface
_HALF_WIDTH = (0.02, 0.045)
_ABOVE_NOSE = (0.02, 0.065)
_DEPTH = 0.04


def eye_region(body: BodyModel) -> np.ndarray:
    """Indices of the rest mesh's eye-region vertices (the rule above)."""
    v = body.v_template.detach().cpu().numpy()
    head = body.skin_dense.detach().cpu().numpy()[:, HEAD] > 0.5
    midline = head & (np.abs(v[:, 0]) < 0.005)
    if not midline.any():
        raise ValueError("the body has no head vertices on its midline to find the nose tip")
    tip = v[np.argmax(np.where(midline, v[:, 2], -np.inf))]
    x, y, z = np.abs(v[:, 0]), v[:, 1] - tip[1], v[:, 2]
    sel = (head & (x > _HALF_WIDTH[0]) & (x < _HALF_WIDTH[1]) & (y > _ABOVE_NOSE[0]) & (y < _ABOVE_NOSE[1])
           & (z > tip[2] - _DEPTH))
    idx = np.flatnonzero(sel)
    if len(idx) < 10:
        raise ValueError(f"the eye-region rule found {len(idx)} vertices on this mesh; expected a face")
    return idx


def eye_offsets(body: BodyModel, betas: Tensor) -> Tensor:
    """(B,3) float64: the eye midpoint minus the head joint on the rest body of each of (B,10) betas, in
    the head joint's frame (its rest rotation is the identity: +y up, +z forward, +x to the body's left)."""
    idx = torch.as_tensor(eye_region(body))
    betas = betas.to(torch.float32)
    v = body.rest_vertices(betas)[:, idx].double().mean(1)
    v[:, 0] = 0.0  # on the midline (the mesh is symmetric; this drops float noise)
    v[:, 2] -= EYE_DEPTH
    return v - body.rest_joints(betas)[:, HEAD].double()
