"""Planning in the latent space (paper §Planning): straight latent lines and Adam through G.

A start/goal pair becomes z_s = E(theta_s, c), z_g = E(theta_g, c); a latent path z_{s:g} of T
waypoints (T = 200 in the paper) maps to a joint path theta_{s:g} = G(z_{s:g}, c). Because G is
differentiable, any differentiable cost of the joint path can be minimised over the interior
latent waypoints with Adam (the paper's "arbitrary optimisation criteria"), ends fixed at z_s and
z_g, every waypoint projected back into the latent cube [0, 1]^6 after each step.

Built-in costs (v_t = theta_t - theta_{t-1}, a and j likewise, radians per step):
``velocity`` sum ||v||^2, ``acceleration`` sum ||a||^2, ``jerk`` sum ||j||^2 and
``mix`` sum ||v||^2 + alpha sum ||a||^2 + beta sum ||j||^2 (paper: alpha = beta = 0.5) and
``length`` sum ||v|| (issue 22; sqrt(||v||^2 + 1e-10), smooth at rest).
A user cost is any callable ``cost(theta (T, 6) torch radians) -> scalar tensor``.

An optional **collision term** uses the discriminator: D scores free data postures high, so
``collision_weight * mean_t softplus(-D(theta_t, c))`` pushes the path's postures toward what D
believes is free space, bending a colliding line before CAG has to repair it.

Many paths are optimised at once as one batch (each path's latent waypoints are independent
parameters, so the batch sum has the same gradient per path as optimising them one by one).
Everything here is pure: tensors and arrays in, a result out; nothing is written or logged.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from latentcgan.errors import InputError
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER, scale_joints

OBJECTIVES = ("velocity", "acceleration", "jerk", "mix", "length")
_LENGTH_EPS = 1e-10  # sqrt(||v||^2 + eps): the length's gradient stays finite at rest
#: A user-supplied cost: joint path (T, 6) in radians (torch, differentiable) -> scalar tensor.
PathCost = Callable[[torch.Tensor], torch.Tensor]

_LOWER = torch.tensor(JOINT_LOWER, dtype=torch.float32)
_RANGE = torch.tensor(JOINT_UPPER - JOINT_LOWER, dtype=torch.float32)


# ----------------------------------------------------------------------------------- costs
def cost_terms(theta) -> dict[str, np.ndarray]:
    """Sum ||v||^2, sum ||a||^2, sum ||j||^2 of joint paths (..., T, 6) (numpy, radians).

    Returns arrays of the leading shape (a float for one path): keys ``v``, ``a``, ``j``.
    """
    theta = np.asarray(theta, dtype=float)
    v = np.diff(theta, axis=-2)
    a = np.diff(v, axis=-2)
    j = np.diff(a, axis=-2)
    return {k: (d**2).sum(axis=(-2, -1)) for k, d in (("v", v), ("a", a), ("j", j))}


def _terms(theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(B,) sums of squared velocity, acceleration and jerk of paths (B, T, 6)."""
    v = theta[:, 1:] - theta[:, :-1]
    a = v[:, 1:] - v[:, :-1]
    j = a[:, 1:] - a[:, :-1]
    return (v**2).sum((1, 2)), (a**2).sum((1, 2)), (j**2).sum((1, 2))


def objective_cost(
    objective: str | PathCost, theta: torch.Tensor, alpha: float = 0.5, beta: float = 0.5
) -> torch.Tensor:
    """Per-path cost (B,) of joint paths ``theta`` (B, T, 6) radians under ``objective``."""
    if callable(objective):
        costs = [objective(path) for path in theta]
        for c in costs:
            if not (isinstance(c, torch.Tensor) and c.numel() == 1):
                raise InputError("a user cost must return a scalar torch tensor per (T, 6) path")
        return torch.stack([c.reshape(()) for c in costs])
    v, a, j = _terms(theta)
    if objective == "velocity":
        return v
    if objective == "acceleration":
        return a
    if objective == "jerk":
        return j
    if objective == "mix":
        return v + alpha * a + beta * j
    if objective == "length":
        step = theta[:, 1:] - theta[:, :-1]
        return torch.sqrt((step**2).sum(-1) + _LENGTH_EPS).sum(-1)
    raise InputError(
        f"objective {objective!r}: expected one of {', '.join(OBJECTIVES)} or a callable"
    )


# ----------------------------------------------------------------------------------- paths
def latent_line(z_start, z_goal, steps: int = 200) -> np.ndarray | torch.Tensor:
    """Evenly spaced latent waypoints (B, T, 6) from z_start (B, 6) to z_goal (B, 6), ends included.

    Works on numpy arrays or torch tensors (returns the same kind).
    """
    if steps < 2:
        raise InputError(f"steps={steps}: a latent path needs at least 2 waypoints")
    if isinstance(z_start, torch.Tensor):
        t = torch.linspace(0.0, 1.0, steps, dtype=z_start.dtype, device=z_start.device)
        t = t[None, :, None]
        return z_start[:, None] + t * (z_goal - z_start)[:, None]
    z_start, z_goal = np.atleast_2d(z_start), np.atleast_2d(z_goal)
    t = np.linspace(0.0, 1.0, steps)[None, :, None]
    return z_start[:, None] + t * (z_goal - z_start)[:, None]


def _device(network: torch.nn.Module) -> torch.device:
    p = next(network.parameters(), None)
    return p.device if p is not None else torch.device("cpu")


def condition_gates(network: torch.nn.Module, depth) -> list[torch.Tensor]:
    """A network's condition features for images (K, 60, 80) or (K, 1, 60, 80), no gradient
    (on the network's device)."""
    d = torch.as_tensor(np.asarray(depth, dtype=np.float32), device=_device(network))
    if d.dim() == 2:
        d = d[None]
    with torch.no_grad():
        return [g.detach() for g in network.condition_features(d)]


def generate_paths(
    generator: torch.nn.Module, z: torch.Tensor, gates: list[torch.Tensor], index: torch.Tensor
) -> torch.Tensor:
    """theta = G(z, c) in radians (B, T, 6) for latent paths z (B, T, 6); index (B,) into gates.

    Latents and G's scaled output are clamped to [0, 1] as in ``LatentModel.generate``.
    """
    b, t, _ = z.shape
    flat = z.clamp(0.0, 1.0).reshape(b * t, 6)
    index = torch.as_tensor(index, device=gates[0].device)
    out = generator.forward_features(flat, gates, index.repeat_interleave(t))
    lower, span = _LOWER.to(out.device), _RANGE.to(out.device)
    return (out.clamp(0.0, 1.0) * span + lower).reshape(b, t, 6)


def joint_array(theta: torch.Tensor) -> np.ndarray:
    """A joint path tensor as float64 radians, clipped to the joint ranges (float32 rounding of
    G's clamped output can land 1e-7 rad outside them)."""
    return np.clip(theta.detach().double().cpu().numpy(), JOINT_LOWER, JOINT_UPPER)


def encode_postures(
    encoder: torch.nn.Module, theta, gates: list[torch.Tensor], index: torch.Tensor
) -> torch.Tensor:
    """z = E(theta, c) (B, 6) for postures (B, 6) radians under gates indexed by index (B,)."""
    x = torch.as_tensor(scale_joints(np.asarray(theta, dtype=float)), dtype=torch.float32)
    with torch.no_grad():
        return encoder.forward_features(x.to(gates[0].device), gates, index.to(gates[0].device))


# ----------------------------------------------------------------------------------- Adam
@dataclass(frozen=True)
class OptimizeResult:
    """Outcome of a batched latent optimisation."""

    latent_path: np.ndarray
    """(B, T, 6) optimised latent waypoints in [0, 1]^6 (ends = the inputs)."""
    joint_path: np.ndarray
    """(B, T, 6) G(latent_path, c) in radians."""
    cost: np.ndarray
    """(B,) final objective cost per path (without the collision term)."""
    history: np.ndarray
    """(iterations + 1,) mean objective cost over the batch before each step and at the end."""
    seconds: float
    """Wall time of the optimisation loop (all paths together)."""
    iterations: int


def optimize_latent_paths(
    generator: torch.nn.Module,
    gates: list[torch.Tensor],
    index,
    latent_init: torch.Tensor | np.ndarray,
    objective: str | PathCost = "velocity",
    iterations: int = 500,
    lr: float = 3e-4,
    alpha: float = 0.5,
    beta: float = 0.5,
    discriminator: torch.nn.Module | None = None,
    discriminator_gates: list[torch.Tensor] | None = None,
    collision_weight: float = 0.0,
    schedule: str = "cosine",
    budget_s: float | None = None,
) -> OptimizeResult:
    """Adam on the interior waypoints of latent paths ``latent_init`` (B, T, 6); ends fixed.

    Adam's steps have about the size of ``lr`` whatever the gradient, so a constant rate leaves
    the waypoints jittering by ~lr; ``schedule="cosine"`` anneals it to zero over the iterations
    (``"constant"`` keeps it). Each path returns its best iterate (lowest objective + collision
    term seen), so no path ends worse than it started.

    ``gates``: G's condition features (:func:`condition_gates`), ``index`` (B,) picks each path's
    condition. With ``collision_weight`` > 0, ``discriminator`` (and its gates) adds the
    collision term of the module docstring. The networks' weights are not changed.
    ``budget_s`` (wall-clock seconds) stops before an iteration that would not fit; the result's
    ``iterations`` counts those run.
    """
    if iterations < 0:
        raise InputError(f"iterations={iterations}: expected >= 0")
    if not lr > 0:
        raise InputError(f"lr={lr}: expected a positive learning rate")
    if schedule not in ("cosine", "constant"):
        raise InputError(f"schedule={schedule!r}: expected 'cosine' or 'constant'")
    if collision_weight > 0 and (discriminator is None or discriminator_gates is None):
        raise InputError("collision_weight > 0 needs the discriminator and its condition gates")
    device = gates[0].device
    index = torch.as_tensor(np.asarray(index), dtype=torch.long, device=device)
    if isinstance(latent_init, torch.Tensor):
        z0 = latent_init.detach().to(device=device, dtype=torch.float32).clamp(0.0, 1.0)
    else:
        z0 = torch.as_tensor(np.asarray(latent_init), dtype=torch.float32, device=device)
        z0 = z0.clamp(0.0, 1.0)
    if z0.dim() != 3 or z0.shape[-1] != 6 or z0.shape[1] < 2 or len(index) != len(z0):
        raise InputError(
            f"latent paths: expected (B, T>=2, 6) and index (B,), got {tuple(z0.shape)}"
        )
    nets = [generator] + ([discriminator] if collision_weight > 0 else [])
    saved = [[p.requires_grad for p in net.parameters()] for net in nets]
    for net in nets:
        net.requires_grad_(False)  # gradients for the latents only: no weight grads computed
    t0 = time.perf_counter()
    try:
        inner = z0[:, 1:-1].clone().requires_grad_(True)
        opt = torch.optim.Adam([inner], lr=lr)
        sched = (
            torch.optim.lr_scheduler.CosineAnnealingLR(opt, max(1, iterations))
            if schedule == "cosine"
            else None
        )
        history = []
        t = z0.shape[1]
        best_inner = inner.detach().clone()
        best = torch.full((len(z0),), float("inf"), device=device)

        def loss_of(z_inner):
            z = torch.cat([z0[:, :1], z_inner, z0[:, -1:]], dim=1)
            theta = generate_paths(generator, z, gates, index)
            cost = objective_cost(objective, theta, alpha, beta)
            per_path = cost
            if collision_weight > 0:
                x = ((theta - _LOWER.to(device)) / _RANGE.to(device)).reshape(-1, 6)
                logit = discriminator.forward_features(
                    x, discriminator_gates, index.repeat_interleave(t)
                )
                collision = torch.nn.functional.softplus(-logit).reshape(len(z0), t).mean(1)
                per_path = per_path + collision_weight * collision
            return per_path, cost, theta

        def keep_best(per_path):
            better = per_path.detach() < best
            best[better] = per_path.detach()[better]
            best_inner[better] = inner.detach()[better]

        done = 0
        for _ in range(iterations):
            spent = time.perf_counter() - t0
            if budget_s is not None and (
                spent >= budget_s or (done and spent * (done + 1) / done > budget_s)
            ):
                break
            done += 1
            opt.zero_grad(set_to_none=True)
            per_path, cost, _ = loss_of(inner)
            history.append(float(cost.detach().mean()))
            keep_best(per_path)
            per_path.sum().backward()
            opt.step()
            if sched is not None:
                sched.step()
            with torch.no_grad():
                inner.clamp_(0.0, 1.0)  # stay in the latent cube (projected Adam)
        with torch.no_grad():
            keep_best(loss_of(inner)[0])
            _, cost, theta = loss_of(best_inner)
            history.append(float(cost.mean()))
            z = torch.cat([z0[:, :1], best_inner, z0[:, -1:]], dim=1)
    finally:
        for net, flags in zip(nets, saved, strict=True):
            for p, flag in zip(net.parameters(), flags, strict=True):
                p.requires_grad_(flag)
    return OptimizeResult(
        latent_path=z.double().cpu().numpy(),
        joint_path=joint_array(theta),
        cost=cost.double().cpu().numpy(),
        history=np.array(history),
        seconds=time.perf_counter() - t0,
        iterations=done,
    )


# ----------------------------------------------------------------------------------- one query
@dataclass(frozen=True)
class LatentPlan:
    """A latent plan for one query."""

    latent_path: np.ndarray
    """(T, 6) latent waypoints."""
    joint_path: np.ndarray
    """(T, 6) G(latent_path, c) in radians (its ends are G(E(start)), G(E(goal)), not exact)."""
    z_start: np.ndarray
    z_goal: np.ndarray
    cost: float | None
    """Final objective cost (None for the straight line)."""
    seconds: float
    """Wall time: encoder + generator (+ optimisation)."""


def plan_latent(
    model,
    depth,
    start,
    goal,
    objective: str | PathCost | None = None,
    steps: int = 200,
    iterations: int = 500,
    lr: float = 3e-4,
    alpha: float = 0.5,
    beta: float = 0.5,
    collision_weight: float = 0.0,
    schedule: str = "cosine",
) -> LatentPlan:
    """Plan one query with a model (``.generator``, ``.encoder``, ``.discriminator``).

    ``depth`` is the condition image (60, 80); ``start``/``goal`` are postures (6,) in radians.
    ``objective=None`` gives the paper's straight latent line; a name of :data:`OBJECTIVES` or a
    user cost runs Adam from that line. No collision check here (see ``repair.cag_repair``).
    """
    from latentcgan.world.scene import validate_postures

    start = validate_postures(start, "start")
    goal = validate_postures(goal, "goal")
    t0 = time.perf_counter()
    index = torch.zeros(1, dtype=torch.long)
    e_gates = condition_gates(model.encoder, depth)
    z_s = encode_postures(model.encoder, start, e_gates, index).clamp(0.0, 1.0)
    z_g = encode_postures(model.encoder, goal, e_gates, index).clamp(0.0, 1.0)
    line = latent_line(z_s, z_g, steps)  # (1, T, 6)
    g_gates = condition_gates(model.generator, depth)
    if objective is None and collision_weight == 0:
        with torch.no_grad():
            theta = generate_paths(model.generator, line, g_gates, index)
        z, cost = line, None
        theta_np = joint_array(theta[0])
        z_np = z[0].double().cpu().numpy()
    else:
        d_gates = condition_gates(model.discriminator, depth) if collision_weight > 0 else None
        result = optimize_latent_paths(
            model.generator,
            g_gates,
            index,
            line,
            objective="velocity" if objective is None else objective,
            iterations=iterations,
            lr=lr,
            alpha=alpha,
            beta=beta,
            discriminator=model.discriminator if collision_weight > 0 else None,
            discriminator_gates=d_gates,
            collision_weight=collision_weight,
            schedule=schedule,
        )
        theta_np, z_np, cost = result.joint_path[0], result.latent_path[0], float(result.cost[0])
    return LatentPlan(
        latent_path=z_np,
        joint_path=theta_np,
        z_start=z_s[0].double().cpu().numpy(),
        z_goal=z_g[0].double().cpu().numpy(),
        cost=cost,
        seconds=time.perf_counter() - t0,
    )


# ----------------------------------------------------------------------------------- candidates
def candidate_controls(candidates: int, seed: int = 0) -> np.ndarray:
    """Control points (K - 1, 6) of the bent candidates, uniform in the cube [0, 1]^6, seeded.

    The same ``seed`` gives the same points for every query and every K: candidate k of K is
    candidate k of any larger K (so a larger K only adds curves).
    """
    if candidates < 1:
        raise InputError(f"candidates={candidates}: expected >= 1 (1 = the straight line alone)")
    rng = np.random.default_rng(seed)
    return rng.uniform(0.0, 1.0, size=(max(0, candidates - 1), 6))


def candidate_curves(z_start, z_goal, controls, steps: int = 200) -> torch.Tensor:
    """K candidate latent paths (K, T, 6) from z_start (6,) to z_goal (6,) (torch or numpy).

    Candidate 0 is the straight line (:func:`latent_line`, bit for bit); candidate k >= 1 is the
    quadratic Bézier curve (1 - t)^2 z_s + 2 t (1 - t) c_k + t^2 z_g through control point
    ``controls[k - 1]`` (:func:`candidate_controls`), t evenly spaced over [0, 1]. Every curve
    stays in the cube (a convex combination of points in it) and has the exact ends.
    """
    zs = torch.as_tensor(z_start, dtype=torch.float32).reshape(1, 6)
    zg = torch.as_tensor(z_goal, dtype=torch.float32).reshape(1, 6)
    line = latent_line(zs, zg, steps)  # (1, T, 6)
    c = torch.as_tensor(np.asarray(controls), dtype=torch.float32).reshape(-1, 6)
    if not len(c):
        return line
    t = torch.linspace(0.0, 1.0, steps, dtype=torch.float32)[None, :, None]
    bent = (1 - t) ** 2 * zs[:, None] + 2 * t * (1 - t) * c[:, None] + t**2 * zg[:, None]
    bent[:, 0], bent[:, -1] = zs, zg
    return torch.cat([line, bent])


def path_lengths(theta) -> np.ndarray:
    """Joint-space length (rad, sum of the segments' L2 norms) of paths (..., T, 6)."""
    return np.linalg.norm(np.diff(np.asarray(theta, dtype=float), axis=-2), axis=-1).sum(-1)


def candidate_order(theta: np.ndarray, objective: str | PathCost | None) -> np.ndarray:
    """Candidate indices best first under the query's objective: ``None`` (the straight-line
    planner's case) ranks by joint-space length (:func:`path_lengths`), a name of
    :data:`OBJECTIVES` or a user cost by :func:`objective_cost`. Ties keep the lower index, so
    the straight line wins among equals."""
    if objective is None:
        cost = path_lengths(theta)
    else:
        with torch.no_grad():
            cost = objective_cost(objective, torch.as_tensor(theta, dtype=torch.float32)).numpy()
    return np.argsort(cost, kind="stable")
