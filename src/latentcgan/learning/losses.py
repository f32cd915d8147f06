"""The four loss terms of V(D, G, E) (paper, eqs. loss_all .. loss_col) and their switches.

Every function is pure: tensors in, ``(loss, metrics)`` out, metrics a dict of floats with
namespaced names (``loss/rec_theta``). The training loop only weights, sums and logs them.

GAN loss form. The paper writes the min-max game: D maximises
log D(theta, c) + log(1 - D(G(z, c), c)) (+ lambda_col log(1 - D(theta_col, c))) and G minimises
log(1 - D(G(z, c), c)). For G we use the **non-saturating** form -log D(G(z, c), c) by default
(``train.gan_loss``): it has the same fixed point, but its gradient does not vanish when D
confidently rejects G's samples, which is exactly the situation early in training and whenever
L_col has taught D that a region is colliding (Goodfellow et al. 2014, §3). ``minimax`` is kept
as an option. D's side is the paper's, written as binary cross-entropy on logits.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def _f(t: torch.Tensor) -> float:
    return float(t.detach())


def switch_weights(
    clearance: torch.Tensor,
    shelf_collision: torch.Tensor,
    *,
    clearance_switch: float,
    lambda_col: float,
    lambda_col_shelf: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-sample switches (paper, §Network Design).

    Returns ``near_ok`` (B,) float: 0 where the robot-shelf clearance is below
    ``clearance_switch`` (lambda_rec = lambda_map = 0 for that sample), else 1; and ``col_weight``
    (B,) float: ``lambda_col_shelf`` where the posture collides with the shelf, else ``lambda_col``
    (meant for colliding postures).
    """
    near_ok = (clearance >= clearance_switch).float()
    col_weight = torch.where(
        shelf_collision,
        torch.as_tensor(lambda_col_shelf, dtype=torch.float32, device=clearance.device),
        torch.as_tensor(lambda_col, dtype=torch.float32, device=clearance.device),
    )
    return near_ok, col_weight


def discriminator_loss(
    real_logit: torch.Tensor,
    fake_logit: torch.Tensor,
    col_logit: torch.Tensor | None,
    col_weight: torch.Tensor | None,
    *,
    lambda_gan: float = 1.0,
) -> tuple[torch.Tensor, dict[str, float]]:
    """D minimises -(lambda_GAN L_GAN + lambda_col L_col).

    ``real_logit`` (B,) on free data postures (target 1), ``fake_logit`` (B,) on G(z, c)
    (target 0), ``col_logit`` (M,) on colliding data postures (target 0), each weighted per sample
    by ``col_weight`` (M,) (lambda_col or lambda_col_shelf; all zero in the ``no_col`` variant).
    """
    l_real = F.softplus(-real_logit).mean()  # -log D(theta)
    l_fake = F.softplus(fake_logit).mean()  # -log(1 - D(G(z)))
    loss = lambda_gan * (l_real + l_fake)
    metrics = {"loss/d_real": _f(l_real), "loss/d_fake": _f(l_fake)}
    if col_logit is not None and col_logit.numel():
        l_col = F.softplus(col_logit)  # -log(1 - D(theta_col)), (M,)
        weighted = (col_weight * l_col).mean()
        loss = loss + weighted
        metrics["loss/col"] = _f(l_col.mean())
        metrics["loss/col_weighted"] = _f(weighted)
    metrics["loss/d_total"] = _f(loss)
    return loss, metrics


def generator_gan_loss(
    fake_logit: torch.Tensor, form: str = "nonsaturating"
) -> tuple[torch.Tensor, dict[str, float]]:
    """G's GAN term on D(G(z, c)) logits (B,): -log D (non-saturating) or log(1 - D) (minimax)."""
    if form == "nonsaturating":
        loss = F.softplus(-fake_logit).mean()
    elif form == "minimax":
        loss = -F.softplus(fake_logit).mean()
    else:
        raise ValueError(f"gan loss form {form!r}: expected nonsaturating or minimax")
    return loss, {"loss/gan_g": _f(loss)}


def reconstruction_loss(
    theta: torch.Tensor,
    theta_rec: torch.Tensor,
    z: torch.Tensor,
    z_rec: torch.Tensor,
    theta_weight: torch.Tensor | None = None,
) -> tuple[torch.Tensor, dict[str, float]]:
    """L_rec = E||G(E(theta, c), c) - theta||^2 + E||E(G(z, c), c) - z||^2 (both directions).

    ``theta``/``theta_rec`` (B, 6) scaled free postures and G(E(theta)); ``z``/``z_rec`` (B', 6)
    uniform codes and E(G(z)); ``theta_weight`` (B,) the clearance switch (0 drops a sample).
    """
    per_theta = ((theta_rec - theta) ** 2).sum(dim=1)  # (B,)
    w = torch.ones_like(per_theta) if theta_weight is None else theta_weight
    l_theta = (w * per_theta).mean()
    l_z = ((z_rec - z) ** 2).sum(dim=1).mean()
    loss = l_theta + l_z
    return loss, {
        "loss/rec_theta": _f(l_theta),
        "loss/rec_z": _f(l_z),
        "loss/rec": _f(loss),
    }


def map_loss(
    theta: torch.Tensor, g_theta: torch.Tensor, weight: torch.Tensor | None = None
) -> tuple[torch.Tensor, dict[str, float]]:
    """L_map = E||G(z = theta, c) - theta||^2 over free postures (B, 6), switch ``weight`` (B,)."""
    per = ((g_theta - theta) ** 2).sum(dim=1)
    w = torch.ones_like(per) if weight is None else weight
    loss = (w * per).mean()
    return loss, {"loss/map": _f(loss)}


def classifier_loss(
    logit: torch.Tensor, collides: torch.Tensor
) -> tuple[torch.Tensor, dict[str, float]]:
    """Extension: a collision classifier's BCE on labelled postures (logit > 0 = collides)."""
    loss = F.binary_cross_entropy_with_logits(logit, collides.float())
    acc = ((logit > 0) == collides).float().mean()
    return loss, {"loss/classifier": _f(loss), "train/classifier_accuracy": _f(acc)}


def line_collision_loss(classifier_logit: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
    """Extension: -log(1 - p_collide) of G(z, c) for z on latent lines, from the classifier."""
    loss = F.softplus(classifier_logit).mean()
    return loss, {
        "loss/line_col": _f(loss),
        "train/line_p_collide": _f(torch.sigmoid(classifier_logit).mean()),
    }


def hard_negative_d_loss(
    logit: torch.Tensor, weight: torch.Tensor
) -> tuple[torch.Tensor, dict[str, float]]:
    """Extension: L_col on the replay buffer's colliding line postures, -log(1 - D(theta_hard))
    (B,) weighted per sample by ``weight`` (B,) (switch weight x factor; 0 for empty slots)."""
    per = F.softplus(logit)
    loss = (weight * per).mean()
    return loss, {"loss/hardneg_d": _f(loss), "hardneg/d_p_free": _f(torch.sigmoid(logit).mean())}


def hard_negative_g_loss(
    logit: torch.Tensor, valid: torch.Tensor
) -> tuple[torch.Tensor, dict[str, float]]:
    """Extension: G's non-saturating GAN term -log D(G(z_hard, c)) on the buffer's codes (B,),
    averaged over the ``valid`` (B,) slots."""
    loss = (valid * F.softplus(-logit)).sum() / valid.sum().clamp(min=1.0)
    return loss, {"loss/hardneg_g": _f(loss)}


def path_loss(
    theta_line: torch.Tensor,
    target: torch.Tensor,
    point_weight: torch.Tensor,
    curve_weight: torch.Tensor | None = None,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Extension (path distillation): G's straight latent line (M, P, 6) against the target
    curves (M, P, 6) at the same parameters, scaled joints; ``point_weight`` (P,) weights the
    points (ends heavier), ``curve_weight`` (M,) the curves (None: alike). Returns the weighted
    mean of the squared distances."""
    per = ((theta_line - target) ** 2).sum(dim=2)  # (M, P)
    per_curve = (per * point_weight).sum(dim=1) / point_weight.sum()
    if curve_weight is None:
        loss = per_curve.mean()
    else:
        loss = (per_curve * curve_weight).sum() / curve_weight.sum().clamp_min(1e-12)
    return loss, {
        "loss/path": _f(loss),
        "train/path_rms": _f(per.mean().sqrt()),
        "train/path_end_rms": _f(torch.cat([per[:, 0], per[:, -1]]).mean().sqrt()),
    }


def smoothness_loss(theta: torch.Tensor, waypoints: int) -> tuple[torch.Tensor, dict[str, float]]:
    """Extension (issue 22): G on triplets (M, S, 3, 6) of a line at t - h, t, t + h (scaled
    joints) -> (waypoints - 2) x the mean squared second difference: an estimate of the sum
    ||a||^2 of a ``waypoints``-waypoint line (scaled joints)."""
    a = theta[:, :, 2] - 2 * theta[:, :, 1] + theta[:, :, 0]
    loss = (waypoints - 2) * (a**2).sum(dim=-1).mean()
    return loss, {"loss/smooth": _f(loss)}


def hard_negative_push_loss(
    x: torch.Tensor,
    x_mined: torch.Tensor,
    deficit: torch.Tensor,
    grad: torch.Tensor,
    valid: torch.Tensor,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Extension (issue 24): the real checker's term on the buffer's codes, the hinge of the
    linearised contact deficit max(0, s + grad . (x - x_mined)) (m) of G's postures ``x``
    (B, 6) against the mined ones ``x_mined`` (B, 6), deficits ``deficit`` (B,) and their
    gradients ``grad`` (B, 6) in the scaled joints, averaged over the ``valid`` (B,) slots."""
    lin = deficit + (grad * (x - x_mined)).sum(dim=1)
    per = valid * F.relu(lin)
    loss = per.sum() / valid.sum().clamp(min=1.0)
    left = (valid * (lin > 0).float()).sum() / valid.sum().clamp(min=1.0)
    return loss, {"loss/hardneg_push": _f(loss), "hardneg/push_active": _f(left)}
