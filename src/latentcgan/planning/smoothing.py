"""Jerk smoothing of a densely free joint path (objective ``jerk``, issue 22).

The path is densified to ``knot_step`` rad and its waypoints q minimise

    sum_k ||q_k - q0_k||^2 + weight * sum_k ||q_{k+3} - 3 q_{k+2} + 3 q_{k+1} - q_k||^2

with both ends fixed (a Whittaker smoother on third differences: Σ‖j‖² of the waypoints
against the distance to the shortened path). The problem is quadratic, so one banded linear
solve gives its minimum exactly (no iterations). The result is clipped to the joint ranges and
densely verified on the scene (with its clearance margin, when the scene is a clearance view);
when it collides, ``weight / 10`` and ``weight / 100`` are tried, and failing those the input
comes back unchanged. Measured on the off-grid queries (``benchmarks/offgrid_plan.py``): on a
shortened path it lowers the executed RMS jerk by ~10 % and the duration by ~5 %; the timing
does the rest (``motion.trajectory``'s jerk filter).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from latentcgan.planning.repair import dense_postures, path_is_free_early
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER, Scene


@dataclass(frozen=True)
class SmoothResult:
    """A densely free path smoothed from a densely free one."""

    path: np.ndarray
    """(W, 6) the smoothed waypoints (rad), the exact ends; the input when no weight was free."""
    weight: float
    """The weight that gave it (0: none did, the input came back)."""
    checks: int
    """Single-posture collision checks of the dense verifications."""
    seconds: float


def third_difference_cost(path: np.ndarray) -> float:
    """Σ‖q_{k+3} - 3 q_{k+2} + 3 q_{k+1} - q_k‖² of waypoints (T, 6) (0 for fewer than 4)."""
    path = np.asarray(path, dtype=float)
    return float((np.diff(path, n=3, axis=0) ** 2).sum()) if len(path) > 3 else 0.0


def whittaker(knots: np.ndarray, weight: float) -> np.ndarray:
    """The minimiser of Σ‖q - knots‖² + weight Σ‖Δ³q‖² with q_0 and q_-1 fixed (K, 6)."""
    from scipy.linalg import solve_banded

    knots = np.asarray(knots, dtype=float)
    n = len(knots)
    if n < 5 or weight <= 0:
        return knots.copy()
    # A = I + weight D^T D, D the (n-3, n) third-difference matrix: symmetric, bandwidth 3
    d = np.zeros((n - 3, n))
    rows = np.arange(n - 3)
    for k, c in enumerate((-1.0, 3.0, -3.0, 1.0)):
        d[rows, rows + k] = c
    a = np.eye(n) + weight * d.T @ d
    inner = slice(1, n - 1)
    rhs = knots[inner] - a[inner][:, [0, n - 1]] @ knots[[0, n - 1]]
    sub = a[inner, inner]
    m = n - 2
    banded = np.zeros((7, m))  # solve_banded's (l + u + 1, m) layout, l = u = 3
    for off in range(-3, 4):
        diag = np.diagonal(sub, off)
        if off >= 0:
            banded[3 - off, off:] = diag
        else:
            banded[3 - off, : m + off] = diag
    out = knots.copy()
    out[inner] = solve_banded((3, 3), banded, rhs)
    return out


def smooth_jerk(
    scene: Scene,
    path: np.ndarray,
    weight: float = 100.0,
    knot_step: float = 0.05,
    max_step: float = 0.01,
) -> SmoothResult:
    """The path (T, 6) densified to ``knot_step`` and smoothed by :func:`whittaker` under
    ``weight``, ``weight / 10``, ``weight / 100`` in turn, the first whose result is densely free
    (``max_step``) on ``scene``; else the input. See the module doc."""
    t0 = time.perf_counter()
    path = np.asarray(path, dtype=float)
    checks = 0
    if weight > 0 and len(path) >= 2:
        knots = dense_postures(path, knot_step)
        for w in (weight, weight / 10, weight / 100):
            out = np.clip(whittaker(knots, w), JOINT_LOWER, JOINT_UPPER)
            out[0], out[-1] = path[0], path[-1]
            free, spent = path_is_free_early(scene, out, max_step)
            checks += spent
            if free:
                return SmoothResult(out, w, checks, time.perf_counter() - t0)
    return SmoothResult(path, 0.0, checks, time.perf_counter() - t0)
