"""Optimising latent paths for a criterion, well conditioned and verified (issue 22).

``optimize_paths`` minimises a differentiable cost of the joint path G(z(t), c) over a latent
curve z(t) from z(0) to z(1) (ends fixed), many paths as one batch. Two forms of the curve:

- ``basis`` (ours): the initial curve plus ``bases`` smooth functions per latent dimension,
  z(t) = z_0(t) + sigmoid(u_0(t) + sum_k c_k k^-p sin(k pi t)) - sigmoid(u_0(t)), u_0 = logit
  z_0; the coefficients c (B, K, 6) are the parameters. Every basis function is zero at the
  ends; the sigmoid keeps the curve in the latent cube [0, 1]^6 without a clamp's dead
  gradients; c = 0 is the initial curve exactly; k^-p, p the objective's order of difference
  (:data:`ORDER`), flattens the coefficients' Hessian (sum ||d^p sin(k pi t)||^2 ~ k^2p).
- ``waypoints``: every interior waypoint is a parameter (a logit offset with L-BFGS). With
  ``method="adam"`` it is the paper's ``latent.optimize_latent_paths`` (projected Adam, cosine
  schedule), as it was.
- ``basis+waypoints``: the basis form, then the waypoints form (L-BFGS) from its result, each
  up to ``iterations``: the smooth bases are far better conditioned on a smooth G; the
  waypoints remove what a G that is jagged at the waypoint scale adds (the committed flow's).

Step rules: ``lbfgs`` (``torch.optim.LBFGS``, strong-Wolfe line search, history 10) or
``adam``. Paths go in groups of :data:`GROUP` (4), one L-BFGS each (a line search shared by
more paths takes the step the roughest allows: 36 paths at once lost half the velocity gain);
a group's loss is the sum over its paths of each one's cost divided by its initial cost, so
each path's gradient is its own, scaled to its size. Iterations stop at ``iterations``, when
an iteration improves that loss by less than ``tol`` relatively (``converged``; L-BFGS's
first, a probe step, is not judged), or before an evaluation the wall-clock ``budget_s`` would
not fit.

Each path keeps its best iterate (lowest cost seen, line-search trials included), so its
returned cost never exceeds its initial cost. With ``verify`` (the real dense collision check)
the kept iterate is checked; where it collides, the recorded earlier iterates that did not
raise the path's cost are checked from the latest back, then the initial curve: the first free
one is returned (``reverted``). With the collision term (``collision_weight`` > 0) the ranking
uses cost + weight x mean_t softplus(-D(theta_t, c)) (D scores free postures high), so a
colliding curve may end with a higher objective than it started, traded for being free.

Costs (joint paths theta (T, 6) radians, v_t = theta_t - theta_{t-1}, a and j likewise):
``velocity`` sum ||v||^2, ``acceleration`` sum ||a||^2, ``jerk`` sum ||j||^2, ``mix``
sum ||v||^2 + alpha sum ||a||^2 + beta sum ||j||^2 (paper alpha = beta = 0.5), ``length``
sum ||v|| (sqrt(||v||^2 + 1e-10), smooth at rest), or a user callable
``cost(theta (T, 6) torch) -> scalar tensor``. Pure: tensors and arrays in, a result out.
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from latentcgan.errors import InputError
from latentcgan.planning.latent import OBJECTIVES as LATENT_OBJECTIVES
from latentcgan.planning.latent import (
    generate_paths,
    joint_array,
    objective_cost,
    optimize_latent_paths,
)
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER

OBJECTIVES = LATENT_OBJECTIVES  # velocity, acceleration, jerk, mix, length
FORMS = ("basis", "waypoints", "basis+waypoints")
METHODS = ("lbfgs", "adam")
#: A dense collision check: joint paths (B, T, 6) radians (numpy) -> (B,) bool, True = free.
#: It may take a keyword ``rows`` (m,): then the fallback passes only the m paths it needs
#: and their rows in the batch (to look up each one's condition); see :func:`_verified`.
Verify = Callable[..., np.ndarray]

_EDGE = 1e-4  # the initial curve is clamped to [_EDGE, 1 - _EDGE] before the logit
GROUP = 4  # paths per L-BFGS (benchmarks: 1 is best, 4 nearly so and 30 % faster, 36 worse)
MAX_EVALS = 3  # L-BFGS evaluations per iteration at most, on average (its line search's budget)
_FALLBACKS = 4  # earlier iterates tried per colliding path (spread over the run), then the start


@dataclass(frozen=True)
class PathOptimization:
    """Outcome of :func:`optimize_paths` (B paths)."""

    latent_path: np.ndarray
    """(B, T, 6) final latent curves in [0, 1]^6; ends = the inputs' ends."""
    joint_path: np.ndarray
    """(B, T, 6) G(latent_path) in radians (float64, clipped to the joint ranges)."""
    cost_before: np.ndarray
    """(B,) objective of the initial curves."""
    cost: np.ndarray
    """(B,) objective of the returned curves (<= cost_before without the collision term)."""
    free: np.ndarray
    """(B,) the returned path is densely free (all True without ``verify``)."""
    reverted: np.ndarray
    """(B,) the kept iterate collided and an earlier free iterate (or the start) was returned."""
    iterations: int
    """Outer iterations actually run (early stop, budget)."""
    converged: bool
    """Stopped because the relative improvement fell below ``tol``."""
    seconds: float
    """Wall time, verification included."""
    history: np.ndarray
    """(iterations + 1,) mean objective over the batch at the start and after each iteration."""


def warm_up() -> None:
    """Pay torch's one-time cost of a first optimiser step (it imports ``torch._dynamo``,
    ~1.5 s on this machine) on a dummy problem, e.g. before a planning clock starts."""
    x = torch.zeros(2, requires_grad=True)
    opt = torch.optim.LBFGS([x], max_iter=1, line_search_fn="strong_wolfe")

    def closure():
        x.grad = None
        loss = ((x - 1.0) ** 2).sum()
        loss.backward()
        return loss

    opt.step(closure)


def path_cost(
    objective, theta: torch.Tensor, alpha: float = 0.5, beta: float = 0.5
) -> torch.Tensor:
    """Per-path cost (B,) of joint paths ``theta`` (B, T, 6) radians (see the module doc)."""
    check_objective(objective)
    return objective_cost(objective, theta, alpha, beta)


def check_objective(objective) -> None:
    """Raise InputError unless ``objective`` is a name of :data:`OBJECTIVES` or a callable."""
    if not (callable(objective) or (isinstance(objective, str) and objective in OBJECTIVES)):
        raise InputError(
            f"objective {objective!r}: expected one of {', '.join(OBJECTIVES)} or a callable"
        )


def sine_basis(steps: int, bases: int, dtype=torch.float32, device=None) -> torch.Tensor:
    """(T, K) sin(k pi t), k = 1..K, t evenly spaced on [0, 1]: zero at both ends."""
    t = torch.linspace(0.0, 1.0, steps, dtype=torch.float64)
    k = torch.arange(1, bases + 1, dtype=torch.float64)
    phi = torch.sin(math.pi * t[:, None] * k[None, :])
    phi[0], phi[-1] = 0.0, 0.0
    return phi.to(dtype=dtype, device=device)


def _validate(objective, form, method, iterations, bases, lr, tol, budget_s, weight, disc):
    check_objective(objective)
    if form not in FORMS:
        raise InputError(f"form {form!r}: expected one of {', '.join(FORMS)}")
    if method not in METHODS:
        raise InputError(f"method {method!r}: expected one of {', '.join(METHODS)}")
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)):
        raise InputError(f"iterations={iterations!r}: expected an integer >= 0")
    if iterations < 0:
        raise InputError(f"iterations={iterations}: expected >= 0")
    if form != "waypoints" and (not isinstance(bases, (int, np.integer)) or bases < 1):
        raise InputError(f"bases={bases!r}: expected an integer >= 1")
    if not (isinstance(lr, (int, float)) and math.isfinite(lr) and lr > 0):
        raise InputError(f"lr={lr!r}: expected a positive step size")
    if not (isinstance(tol, (int, float)) and tol >= 0):
        raise InputError(f"tol={tol!r}: expected >= 0")
    if budget_s is not None and not (
        isinstance(budget_s, (int, float)) and math.isfinite(budget_s) and budget_s > 0
    ):
        raise InputError(f"budget_s={budget_s!r}: expected a positive number of seconds or None")
    if not (isinstance(weight, (int, float)) and weight >= 0):
        raise InputError(f"collision_weight={weight!r}: expected >= 0")
    if weight > 0 and disc is None:
        raise InputError("collision_weight > 0 needs the discriminator and its condition gates")


def optimize_paths(
    generator: torch.nn.Module,
    gates: list[torch.Tensor],
    index,
    latent_init,
    objective,
    *,
    form: str = "basis",
    bases: int = 8,
    method: str = "lbfgs",
    iterations: int = 20,
    lr: float = 1.0,
    tol: float = 1e-3,
    budget_s: float | None = None,
    alpha: float = 0.5,
    beta: float = 0.5,
    verify: Verify | None = None,
    discriminator: torch.nn.Module | None = None,
    discriminator_gates: list[torch.Tensor] | None = None,
    collision_weight: float = 0.0,
    schedule: str = "cosine",
) -> PathOptimization:
    """Minimise ``objective`` of G(z, c) over latent curves ``latent_init`` (B, T, 6); see the
    module doc. ``gates``: G's condition features, ``index`` (B,) each path's condition;
    ``verify`` the dense check; ``discriminator`` (+ its gates) and ``collision_weight`` the
    collision term; ``schedule`` the paper's Adam learning-rate schedule (``cosine`` or
    ``constant``; the other forms ignore it). Networks' weights are not changed."""
    disc = None if discriminator is None or discriminator_gates is None else discriminator
    _validate(objective, form, method, iterations, bases, lr, tol, budget_s, collision_weight, disc)
    t_start = time.perf_counter()
    device = gates[0].device
    index = torch.as_tensor(np.asarray(index), dtype=torch.long, device=device).reshape(-1)
    z0 = torch.as_tensor(np.asarray(latent_init, dtype=np.float32), device=device)
    if isinstance(latent_init, torch.Tensor):
        z0 = latent_init.detach().to(device=device, dtype=torch.float32)
    if z0.dim() != 3 or z0.shape[-1] != 6 or z0.shape[1] < 4 or len(index) != len(z0):
        raise InputError(
            f"latent paths: expected (B, T>=4, 6) and index (B,), got {tuple(z0.shape)} "
            f"and {tuple(index.shape)}"
        )
    if not torch.isfinite(z0).all():
        raise InputError("latent paths: expected finite values")
    z0 = z0.clamp(0.0, 1.0)
    n, steps = z0.shape[0], z0.shape[1]
    weight = float(collision_weight)
    lower = torch.as_tensor(JOINT_LOWER, dtype=torch.float32, device=device)
    span = torch.as_tensor(JOINT_UPPER - JOINT_LOWER, dtype=torch.float32, device=device)

    def evaluate(z, rows=None):  # -> objective (m,), objective + collision term (m,), theta
        idx = index if rows is None else index[rows]
        theta = generate_paths(generator, z, gates, idx)
        obj = path_cost(objective, theta, alpha, beta)
        if weight == 0:
            return obj, obj, theta
        x = ((theta - lower) / span).reshape(-1, 6)
        logit = disc.forward_features(x, discriminator_gates, idx.repeat_interleave(steps))
        coll = torch.nn.functional.softplus(-logit).reshape(len(z), steps).mean(1)
        return obj, obj + weight * coll, theta

    nets = [generator] + ([disc] if weight > 0 else [])
    saved = [[p.requires_grad for p in net.parameters()] for net in nets]
    for net in nets:
        net.requires_grad_(False)  # gradients for the latent curves only
    try:
        with torch.no_grad():
            obj0, total0, _ = evaluate(z0)
        if form == "waypoints" and method == "adam":  # the paper's optimiser, as it was
            z_best, iters, converged, history, snapshots = _paper_adam(
                generator, gates, index, z0, objective, iterations, lr, alpha, beta,
                disc, discriminator_gates, weight, budget_s, t_start, schedule,
            )  # fmt: skip
        else:
            order = ORDER.get(objective, 1) if isinstance(objective, str) else 1
            first = "basis" if form == "basis+waypoints" else form
            z_best, iters, converged, history, snapshots = _grouped(
                evaluate, z0, obj0, total0, first, bases, method, iterations, lr, tol,
                budget_s, t_start, order, GROUP,
            )  # fmt: skip
            if form == "basis+waypoints":  # then every waypoint, from the basis' result
                with torch.no_grad():
                    obj1, total1, _ = evaluate(z_best)
                z_best, iters2, converged, history2, snapshots2 = _grouped(
                    evaluate, z_best, obj1, total1, "waypoints", bases, method, iterations, lr,
                    tol, budget_s, t_start, order, GROUP,
                )  # fmt: skip
                iters, history = iters + iters2, history + history2[1:]
                snapshots = snapshots + snapshots2
        with torch.no_grad():
            obj, total, theta = evaluate(z_best)
            worse = total > total0  # rounding only: each path's kept iterate is its best
            if worse.any():
                z_best = torch.where(worse[:, None, None], z0, z_best)
                obj, total, theta = evaluate(z_best)
        free = np.ones(n, dtype=bool)
        reverted = np.zeros(n, dtype=bool)
        if verify is not None:
            joint = joint_array(theta)
            free = _verified(verify, joint)
            if not free.all():
                z_best, obj, theta, reverted = _fall_back(
                    np.flatnonzero(~free), snapshots, z_best, obj, theta, free, z0, total0,
                    evaluate, verify,
                )  # fmt: skip
    finally:
        for net, flags in zip(nets, saved, strict=True):
            for p, flag in zip(net.parameters(), flags, strict=True):
                p.requires_grad_(flag)
    return PathOptimization(
        latent_path=z_best.detach().double().cpu().numpy(),
        joint_path=joint_array(theta),
        cost_before=obj0.double().cpu().numpy(),
        cost=obj.detach().double().cpu().numpy(),
        free=free,
        reverted=reverted,
        iterations=iters,
        converged=converged,
        seconds=time.perf_counter() - t_start,
        history=np.asarray(history, dtype=float),
    )


def _verified(verify: Verify, joint: np.ndarray, rows=None, batch=None) -> np.ndarray:
    """``verify`` on paths ``joint`` (m, T, 6), the rows ``rows`` (m,) of the batch ``batch``
    (B, T, 6) (None: the whole batch). A verify with a ``rows`` keyword gets them (so it can
    look up each path's condition); otherwise it gets a full batch of B in which the other
    rows hold a motionless path (their first waypoint repeated: cheap to check), and only the
    wanted verdicts are kept."""
    if _takes_rows(verify):
        out = verify(joint, rows=np.arange(len(joint)) if rows is None else np.asarray(rows))
    elif rows is None:
        out = verify(joint)
    else:
        full = np.repeat(batch[:, :1], joint.shape[1], axis=1)
        full[rows] = joint
        out = np.asarray(verify(full), dtype=bool).reshape(-1)[rows]
    free = np.asarray(out, dtype=bool).reshape(-1)
    if free.shape != (len(joint),):
        raise InputError(f"verify returned shape {free.shape}: expected ({len(joint)},) booleans")
    return free


def _takes_rows(verify) -> bool:
    try:
        return "rows" in inspect.signature(verify).parameters
    except (TypeError, ValueError):  # a builtin without a signature
        return False


def _fall_back(bad, snapshots, z, obj, theta, free, z0, total0, evaluate, verify):
    """For the colliding paths ``bad``: the latest of up to ``_FALLBACKS`` recorded iterates
    (spread over the run) that is densely free and not worse than the start by the ranking
    cost, else the start if it is free, else the kept iterate (still colliding). Updates
    ``free`` in place; returns the new z, obj, theta and ``reverted``."""
    z, obj, theta = z.clone(), obj.clone(), theta.clone()
    batch = joint_array(theta)
    reverted = np.zeros(len(free), dtype=bool)
    pick = []
    if snapshots:
        pick = np.unique(np.linspace(len(snapshots) - 1, 0, _FALLBACKS).round().astype(int))
    left = np.asarray(bad, dtype=int)
    for snap in [*(snapshots[i] for i in pick[::-1]), None]:
        if not len(left):
            break
        rows = torch.as_tensor(left, device=z.device)
        with torch.no_grad():
            o, tot, th = evaluate((z0 if snap is None else snap)[rows], rows)
        ok = np.ones(len(left), bool) if snap is None else (tot <= total0[rows]).cpu().numpy()
        if ok.any():
            f = np.zeros(len(left), dtype=bool)
            f[ok] = _verified(verify, joint_array(th[torch.as_tensor(ok)]), left[ok], batch)
            for i in np.flatnonzero(f):
                b = left[i]
                z[b] = (z0 if snap is None else snap)[b]
                obj[b], theta[b] = o[i], th[i]
                free[b] = reverted[b] = True
            left = left[~f]
    return z, obj, theta, reverted


# ----------------------------------------------------------------------------------- forms
#: Basis k is scaled by k^-p: sum ||d^p theta||^2 of sin(k pi t) grows as k^(2p), so with p
#: the objective's order of difference the coefficients' Hessian is about flat for a smooth G.
ORDER = {"velocity": 1, "length": 1, "acceleration": 2, "mix": 1, "jerk": 3}


def _curve(form: str, z0: torch.Tensor, bases: int, order: int = 1):
    """(initial parameters, params -> latent curve (B, T, 6)) of a form (not the paper's Adam).

    z = z0 + sigmoid(logit z0 + offset) - sigmoid(logit z0): exactly z0 at offset 0 (the logit
    of a clamped z0 need not round-trip), inside the cube up to the clamp's 1e-4 otherwise."""
    n, steps, _ = z0.shape
    u0 = torch.logit(z0.clamp(_EDGE, 1 - _EDGE))
    s0 = torch.sigmoid(u0)

    def through(offset):  # (B, T, 6) logit offsets -> latent curve with the exact ends
        z = (z0 + (torch.sigmoid(u0 + offset) - s0)).clamp(0.0, 1.0)
        return torch.cat([z0[:, :1], z[:, 1:-1], z0[:, -1:]], dim=1)

    if form == "basis":
        phi = sine_basis(steps, bases, z0.dtype, z0.device)  # (T, K)
        phi = phi / torch.arange(1, bases + 1, dtype=z0.dtype, device=z0.device) ** order
        c0 = torch.zeros(n, bases, 6, dtype=z0.dtype, device=z0.device)
        return c0, lambda c: through(torch.einsum("tk,bkd->btd", phi, c))  # c (B, K, 6)
    zero = torch.zeros(n, 1, 6, dtype=z0.dtype, device=z0.device)
    c0 = torch.zeros(n, steps - 2, 6, dtype=z0.dtype, device=z0.device)
    return c0, lambda c: through(torch.cat([zero, c, zero], dim=1))  # c (B, T - 2, 6)


def _grouped(
    evaluate, z0, obj0, total0, form, bases, method, iters, lr, tol, budget, t0, order, size
):
    """:func:`_run` on groups of ``size`` paths one after the other (each its own L-BFGS: one
    line search shared by many paths takes the step the roughest allows), stitched back into
    the batch; the budget is shared (a group that gets no time keeps its start)."""
    n = len(z0)
    parts = []
    for lo in range(0, n, size):
        rows = torch.arange(lo, min(n, lo + size), device=z0.device)

        def ev(z, sub=None, rows=rows):
            return evaluate(z, rows if sub is None else rows[sub])

        parts.append(
            _run(ev, z0[rows], obj0[rows], total0[rows], form, bases, method, iters, lr, tol,
                 budget, t0, order)
        )  # fmt: skip
    if len(parts) == 1:
        return parts[0]
    z_best = torch.cat([p[0] for p in parts])
    longest = max(len(p[3]) for p in parts)
    sizes = np.array([len(p[0]) for p in parts], dtype=float)
    history = np.average(
        [np.pad(p[3], (0, longest - len(p[3])), mode="edge") for p in parts], axis=0, weights=sizes
    )
    snapshots = []
    for k in range(longest - 1):  # iterate k of every group (its last one where it stopped)
        snap = [p[4][min(k, len(p[4]) - 1)] if p[4] else p[0] for p in parts]
        snapshots.append(torch.cat(snap))
    return z_best, max(p[1] for p in parts), all(p[2] for p in parts), list(history), snapshots


class _OutOfBudget(Exception):
    """Raised inside the closure when the next evaluation would overrun ``budget_s``."""


class _Converged(Exception):
    """Raised inside the closure when the last iteration improved the loss by less than tol."""


def _run(evaluate, z0, obj0, total0, form, bases, method, iterations, lr, tol, budget_s, t0, order):
    """The optimisation of the basis form (or waypoints with L-BFGS): returns the best latent
    curve per path, iterations run, converged, the mean-objective history and one latent
    snapshot per iteration (its last evaluated point, for the fallback).

    L-BFGS runs as one ``step`` of up to ``iterations`` iterations (a step per outer iteration
    would re-evaluate the accepted point every time); its ``tolerance_change`` is ``tol`` times
    the initial loss's. An iteration's loss is its last evaluation's (the line search ends at
    the accepted point); at an iteration's first evaluation the previous one is complete, and
    a relative improvement below ``tol`` stops there (``converged``). The budget is checked before
    every evaluation (an evaluation costs about the mean so far)."""
    c0, curve = _curve(form, z0, bases, order)
    c = c0.clone().requires_grad_(True)
    scale = total0.abs().clamp_min(1e-12)  # each path's loss relative to its start
    loss0 = float((total0 / scale).sum())
    best_total, best_z = total0.clone(), z0.clone()
    by_iteration: dict[int, tuple[float, torch.Tensor, float]] = {}
    evals = [0]
    if method == "lbfgs":
        opt = torch.optim.LBFGS(
            [c], lr=lr, max_iter=max(1, iterations), max_eval=MAX_EVALS * max(1, iterations),
            history_size=10, tolerance_grad=1e-12, tolerance_change=1e-12 * loss0,
            line_search_fn="strong_wolfe",
        )  # fmt: skip
    else:
        opt = torch.optim.Adam([c], lr=lr)
    iteration = [0]  # Adam: the loop's counter; L-BFGS: read from its state

    def closure():
        elapsed = time.perf_counter() - t0
        if budget_s is not None and (
            elapsed >= budget_s or (evals[0] and elapsed * (evals[0] + 1) / evals[0] > budget_s)
        ):
            raise _OutOfBudget
        n = opt.state[c].get("n_iter", 0) if method == "lbfgs" else iteration[0]
        if n >= 3 and n not in by_iteration and tol > 0:  # L-BFGS's first step is a probe
            before, after = by_iteration[n - 2][2], by_iteration[n - 1][2]
            if before - after < tol * abs(before):
                raise _Converged
        opt.zero_grad(set_to_none=True)
        z = curve(c)
        obj, total, _ = evaluate(z)
        loss = (total / scale).sum()
        loss.backward()
        evals[0] += 1
        with torch.no_grad():
            better = total.detach() < best_total
            best_total[better] = total.detach()[better]
            best_z[better] = z.detach()[better]
        by_iteration[n] = (float(obj.detach().mean()), z.detach(), float(loss.detach()))
        return loss

    converged = False
    if iterations and method == "lbfgs":
        try:
            opt.step(closure)
            done = opt.state[c].get("n_iter", 0)
        except _Converged:
            done, converged = opt.state[c]["n_iter"] - 1, True
        except _OutOfBudget:
            done = max(0, opt.state[c].get("n_iter", 1) - 1)  # the last completed iteration
    else:
        done = 0
        try:
            for i in range(iterations):
                iteration[0] = i
                closure()
                opt.step()
                done = i + 1
        except _Converged:
            done, converged = iteration[0] - 1, True
        except _OutOfBudget:
            pass
        else:  # the last step's point
            if iterations and time.perf_counter() - t0 < (budget_s or math.inf):
                iteration[0] = done
                with torch.no_grad():
                    z = curve(c)
                    obj, total, _ = evaluate(z)
                    better = total < best_total
                    best_total[better], best_z[better] = total[better], z[better]
                    by_iteration[done] = (float(obj.mean()), z, 0.0)
    by_iteration[0] = (float(obj0.mean()), z0, loss0)
    history, snapshots = [], []
    for n in range(done + 1):
        if n in by_iteration:
            history.append(by_iteration[n][0])
            snapshots.append(by_iteration[n][1])
        else:
            history.append(history[-1])
    return best_z, done, converged, history, snapshots[1:]


def _paper_adam(
    generator, gates, index, z0, objective, iterations, lr, alpha, beta, disc, d_gates, weight,
    budget_s, t0, schedule,
):  # fmt: skip
    """The paper's form and rule: ``latent.optimize_latent_paths`` (cosine schedule)."""
    remaining = None if budget_s is None else max(1e-9, budget_s - (time.perf_counter() - t0))
    res = optimize_latent_paths(
        generator,
        gates,
        index.cpu().numpy(),
        z0,
        objective=objective,
        iterations=iterations,
        lr=lr,
        alpha=alpha,
        beta=beta,
        discriminator=disc,
        discriminator_gates=d_gates,
        collision_weight=weight,
        schedule=schedule,
        budget_s=remaining,
    )
    z = torch.as_tensor(res.latent_path, dtype=torch.float32, device=z0.device)
    return z, res.iterations, False, list(res.history), []
