"""FLAG training objectives (Eqs. 5-8 of the paper)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import Tensor

from flag_avatar import rotations as R
from flag_avatar.body.kinematics import FK
from flag_avatar.body.skeleton import NUM_JOINTS, OBSERVED_JOINTS, POSE_DIM
from flag_avatar.data.contacts import FOOT_JOINTS

from .flow import ConditionalRealNVP, standard_normal_logprob

LOG_2PI = math.log(2.0 * math.pi)
HEAD, WRISTS = OBSERVED_JOINTS[0], list(OBSERVED_JOINTS[1:])


def flow_nll(flow: ConditionalRealNVP, pose: Tensor, context: Tensor) -> dict[str, Tensor]:
    """Eq. 5: NLL of the full flow plus the NLL of every supervised sub-flow (first k blocks, a standard
    normal on its intermediate z), weighted k / K and normalised by the weights. Values are per
    dimension (nats / 66) so learning rates do not depend on the pose size."""
    parts = flow.forward_intermediate(pose, context)
    n_blocks = len(flow.blocks)
    out: dict[str, Tensor] = {}
    total = pose.new_zeros(())
    wsum = 0.0
    for k, z, ld in parts:
        nll = -(standard_normal_logprob(z) + ld).mean() / POSE_DIM
        w = k / n_blocks
        total = total + w * nll
        wsum += w
        out["nll" if k == n_blocks else f"nll_{k}"] = nll
    out["loss"] = total / wsum
    return out


def stationary_penalty(flow: ConditionalRealNVP, mode: Tensor, context: Tensor, frames: int) -> Tensor:
    """Mean |d log|det J(x)| / dx|^2 per dimension at the decoded modes x of the first `frames` rows.
    log p(x | c) = log N(f(x); 0, I) + log|det J(x)| and the first term's gradient is zero where f(x) = 0,
    so this is the pose density's gradient at the mode: zero makes the mode a stationary point of it.
    Differentiable in the flow's weights (double backpropagation)."""
    grad = logdet_gradient(flow, mode[:frames], context[:frames], create_graph=True)
    return grad.square().sum(-1).mean() / POSE_DIM


def logdet_gradient(flow: ConditionalRealNVP, pose: Tensor, context: Tensor,
                    create_graph: bool = False) -> Tensor:
    """d log|det J(x)| / dx at each row's pose x (the pose density's gradient where f(x) = 0)."""
    x = pose.detach().requires_grad_(True)
    _, logdet = flow(x, context)
    (grad,) = torch.autograd.grad(logdet.sum(), x, create_graph=create_graph)
    return grad


def gaussian_nll(z: Tensor, mu: Tensor, log_sigma: Tensor) -> Tensor:
    """-log N(z; mu, diag(sigma^2)) per sample."""
    return (log_sigma + 0.5 * ((z - mu) * torch.exp(-log_sigma)) ** 2 + 0.5 * LOG_2PI).sum(-1)


def rotation_distance(aa_pred: Tensor, aa_true: Tensor) -> Tensor:
    """Mean squared Frobenius distance between local rotation matrices (no axis-angle wrap issues)."""
    m1 = R.axis_angle_to_matrix(aa_pred.reshape(-1, NUM_JOINTS, 3))
    m2 = R.axis_angle_to_matrix(aa_true.reshape(-1, NUM_JOINTS, 3))
    return ((m1 - m2) ** 2).sum((-1, -2)).mean()


def rot6d_distance(pose6d: Tensor, aa_true: Tensor) -> Tensor:
    m1 = R.rot6d_to_matrix(pose6d)
    m2 = R.axis_angle_to_matrix(aa_true.reshape(-1, NUM_JOINTS, 3))
    return ((m1 - m2) ** 2).sum((-1, -2)).mean()


def pose_terms(pred_rot: Tensor, pred_joints: Tensor, true_rot: Tensor, true_joints: Tensor,
               pair_rate: float | None = None) -> dict[str, Tensor]:
    """What a decoded pose is judged on: local rotations (B,22,3,3) as a mean squared Frobenius distance
    per joint, joints (B,22,3) root-relative and the wrists head-relative, as mean distances in metres;
    with `pair_rate` (frames per second of a batch of pairs) also their `error_speed` ("speed").
    Joints may carry any translation (only differences count), so the dataset's joints need no FK."""
    def rel(j: Tensor) -> Tensor:
        return j - j[:, :1]

    hand = (pred_joints[:, WRISTS] - pred_joints[:, HEAD : HEAD + 1]) - (
        true_joints[:, WRISTS] - true_joints[:, HEAD : HEAD + 1])
    terms = {
        "rot": (pred_rot - true_rot).square().sum((-1, -2)).mean(),
        "joints": (rel(pred_joints) - rel(true_joints)).norm(dim=-1).mean(),
        "wrist": hand.norm(dim=-1).mean(),
    }
    if pair_rate is not None:
        terms["speed"] = error_speed(pred_joints, true_joints, pair_rate)
        terms["foot_speed"] = error_speed(pred_joints, true_joints, pair_rate, FOOT_JOINTS)
    return terms


def error_speed(pred_joints: Tensor, true_joints: Tensor, rate: float,
                joints: Sequence[int] | None = None) -> Tensor:
    """For a batch of pairs (first half frames t, second half the frames t - 1 of the same clips): the
    mean speed (m/s) at which the head-relative joint error changes from one frame to the next. Jitter
    is measured on head-aligned joints, so an error that holds still adds none. `joints`: of these only.
    With the head where it is tracked, a foot's error speed is how fast it slides while the true foot is
    planted."""
    e = (pred_joints - pred_joints[:, HEAD : HEAD + 1]) - (true_joints - true_joints[:, HEAD : HEAD + 1])
    if joints is not None:
        e = e[:, list(joints)]
    h = e.shape[0] // 2
    return ((e[:h] - e[h : 2 * h]).norm(dim=-1) * rate).mean()


def pose_loss(terms: dict[str, Tensor], w_wrist: float, w_joints: float = 1.0,
              w_speed: float = 0.0, w_foot_speed: float = 0.0) -> Tensor:
    loss = terms["rot"] + w_joints * terms["joints"] + w_wrist * terms["wrist"]
    if "speed" in terms:
        loss = loss + w_speed * terms["speed"]
    if "foot_speed" in terms and w_foot_speed:
        loss = loss + w_foot_speed * terms["foot_speed"]
    return loss


def decoded_pose_terms(fk: FK, betas: Tensor, aa_pred: Tensor, aa_true: Tensor,
                       true_joints: Tensor, pair_rate: float | None = None) -> dict[str, Tensor]:
    """`pose_terms` of a predicted axis-angle pose against the true pose and its joints."""
    j, _ = fk(betas, aa_pred.reshape(-1, NUM_JOINTS, 3))
    m1 = R.axis_angle_to_matrix(aa_pred.reshape(-1, NUM_JOINTS, 3))
    m2 = R.axis_angle_to_matrix(aa_true.reshape(-1, NUM_JOINTS, 3))
    return pose_terms(m1, j, m2, true_joints, pair_rate)


def mjp_loss(pred: Tensor, target: Tensor, visible: Tensor) -> Tensor:
    """Eq. 6: squared error of the predicted (normalised) 6D + position features of masked joints."""
    masked = (~visible).to(pred.dtype).unsqueeze(-1)
    denom = masked.sum() * pred.shape[-1]
    return (((pred - target) ** 2) * masked).sum() / denom.clamp_min(1.0)


def lra_losses(flow: ConditionalRealNVP, context: Tensor, mu: Tensor, log_sigma: Tensor, pose: Tensor,
               z_star: Tensor, betas: Tensor, fk: FK | None = None,
               target_joints: Tensor | None = None, latent_trains_mu: bool = True,
               pair_rate: float | None = None) -> dict[str, Tensor]:
    """Eq. 8 against the frozen flow's oracle latent z* = f_theta^-1(pose): NLL of z* under N(mu, sigma)
    (per dimension), ||mu - z*||^2 (per dimension), and the pose decoded from mu, f_theta(mu), against
    the true pose: rotations, and with FK root-relative joints and head-relative wrists (`pose_terms`),
    with `pair_rate` also the `error_speed` of a batch of pairs.
    `target_joints` are the true joints; without them they come from FK of the true pose.
    With `latent_trains_mu` False the two latent terms see mu detached: mu is then moved only by the
    decoded pose, and sigma learns the spread of z* around it."""
    mu_latent = mu if latent_trains_mu else mu.detach()
    out = {
        "lra_nll": gaussian_nll(z_star, mu_latent, log_sigma).mean() / POSE_DIM,
        "lra_mu": ((mu_latent - z_star) ** 2).mean(),
    }
    decoded, _ = flow.inverse(mu, context)
    if fk is None:
        out["lra_pose"] = rotation_distance(decoded, pose)
        return out
    if target_joints is None:
        target_joints = fk(betas, pose.reshape(-1, NUM_JOINTS, 3))[0]
    terms = decoded_pose_terms(fk, betas, decoded, pose, target_joints, pair_rate)
    out.update({"lra_pose": terms["rot"], "lra_joints": terms["joints"], "lra_wrist": terms["wrist"]})
    if "speed" in terms:
        out["lra_speed"], out["lra_foot_speed"] = terms["speed"], terms["foot_speed"]
    return out
