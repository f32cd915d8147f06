"""Random quadratic Bézier curves in joint space, and the distillation targets made of them.

A curve from start to goal through one control point drawn uniformly in the joint ranges,
sampled at ``steps`` postures evenly in its parameter. The first free one of K such curves is a
strong baseline on our queries (issue 11: 52 % of the test queries at K = 64), and the
*shortest* free one of a query is smooth, one control point, and similar for nearby queries —
which makes it a good target for path distillation (``train.lambda_path``): the ``path_targets``
stage finds it for many region-to-region queries on the training conditions.

A curve counts as free when none of its ``steps`` postures collides (the Table 1 rule); checked
coarse first (every ``coarse``-th posture of every candidate in one batch), then in full for the
candidates that pass.
"""

from __future__ import annotations

import numpy as np

from latentcgan.config import PathTargetsParams, QueriesParams
from latentcgan.world.queries import make_queries
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER, Condition, Scene


def quadratic_bezier(
    start: np.ndarray, control: np.ndarray, goal: np.ndarray, steps: int
) -> np.ndarray:
    """Curves (K, steps, 6) from ``start`` (6,) to ``goal`` (6,) through ``control`` (K, 6)."""
    t = np.linspace(0.0, 1.0, steps)[None, :, None]  # (1, T, 1)
    c = np.asarray(control, dtype=float)[:, None, :]  # (K, 1, 6)
    return (1 - t) ** 2 * start + 2 * (1 - t) * t * c + t**2 * goal


def random_controls(rng: np.random.Generator, k: int) -> np.ndarray:
    """``k`` control points (k, 6) uniform in the joint ranges (radians)."""
    return JOINT_LOWER + rng.random((k, 6)) * (JOINT_UPPER - JOINT_LOWER)


def free_curves(scene: Scene, curves: np.ndarray, coarse: int = 10) -> np.ndarray:
    """(K,) bool: which curves (K, T, 6) have no colliding posture (scene's condition)."""
    k, t, _ = curves.shape
    coarse_idx = np.unique(np.r_[np.arange(0, t, max(1, coarse)), t - 1])
    hit = scene.collides(curves[:, coarse_idx].reshape(-1, 6)).reshape(k, -1).any(axis=1)
    free = ~hit
    if free.any():
        rest = np.setdiff1d(np.arange(t), coarse_idx)
        idx = np.flatnonzero(free)
        hit2 = scene.collides(curves[idx][:, rest].reshape(-1, 6)).reshape(len(idx), -1)
        free[idx[hit2.any(axis=1)]] = False
    return free


def joint_length(curves: np.ndarray) -> np.ndarray:
    """(K,) summed joint-space step lengths of curves (K, T, 6) (radians)."""
    return np.linalg.norm(np.diff(curves, axis=1), axis=2).sum(axis=1)


def shortest_free_curve(
    scene: Scene,
    start: np.ndarray,
    goal: np.ndarray,
    rng: np.random.Generator,
    candidates: int,
    steps: int,
    coarse: int = 10,
) -> np.ndarray | None:
    """The shortest free one (steps, 6) of the straight line and ``candidates`` - 1 random
    quadratic Bézier curves from ``start`` to ``goal``; None when none is free."""
    controls = random_controls(rng, candidates)
    controls[0] = 0.5 * (start + goal)  # the straight line
    curves = quadratic_bezier(start, controls, goal, steps)
    free = free_curves(scene, curves, coarse)
    if not free.any():
        return None
    idx = np.flatnonzero(free)
    return curves[idx[np.argmin(joint_length(curves[idx]))]]


def distillation_targets(
    params: PathTargetsParams, scene: Scene | None = None
) -> tuple[dict, dict]:
    """The ``path_targets`` stage: region-to-region queries on the *training* conditions (drawn
    like the ``queries`` stage's, with seeds ``params.seed + r`` for ``r < params.rounds``, so
    they differ from Table 1's train queries), each answered by its shortest free curve.

    Returns the arrays of ``data/path_targets.npz`` — ``condition_index`` (P,), ``start`` and
    ``goal`` (P, 6) radians, ``targets`` (P, points, 6) radians at t = j / (points - 1) — and a
    metrics dict (queries tried, targets found)."""
    scene = scene or Scene()
    rows: dict[str, list] = {"condition_index": [], "start": [], "goal": [], "targets": []}
    tried = 0
    pick = np.linspace(0, params.steps - 1, params.points).round().astype(int)
    for r in range(params.rounds):
        qp = QueriesParams(
            per_condition=params.per_condition,
            seed=params.seed + r,
            splits=("train",),
            max_conditions=params.max_conditions,
        )
        queries, _ = make_queries(qp, scene)
        for q in range(len(queries)):
            tried += 1
            scene.set_condition(Condition(*map(float, queries.condition[q])))
            rng = np.random.default_rng(
                np.random.SeedSequence([params.seed, r, int(queries.condition_index[q]), q])
            )
            curve = shortest_free_curve(
                scene, queries.start[q], queries.goal[q], rng, params.candidates, params.steps
            )
            if curve is None:
                continue
            rows["condition_index"].append(int(queries.condition_index[q]))
            rows["start"].append(queries.start[q])
            rows["goal"].append(queries.goal[q])
            rows["targets"].append(curve[pick])
    arrays = {
        "condition_index": np.array(rows["condition_index"], dtype=np.int64),
        "start": np.array(rows["start"], dtype=float).reshape(-1, 6),
        "goal": np.array(rows["goal"], dtype=float).reshape(-1, 6),
        "targets": np.array(rows["targets"], dtype=float).reshape(-1, params.points, 6),
    }
    found = len(arrays["condition_index"])
    return arrays, {"queries": tried, "targets": found, "found_pct": 100 * found / max(1, tried)}
