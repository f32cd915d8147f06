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
from latentcgan.world.queries import REGION_PAIRS, make_queries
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


def pair_index(a: str, b: str) -> int:
    """Index in ``queries.REGION_PAIRS`` of the unordered pair of regions ``a``, ``b``."""
    for n, pair in enumerate(REGION_PAIRS):
        if {a, b} == set(pair):
            return n
    raise ValueError(f"no region pair {a!r}, {b!r}")


def shared_draws(params: PathTargetsParams) -> np.ndarray:
    """(6, candidates - 1, 6) control points (``shared``) or offsets (``shared_offset``) per
    unordered region pair, seeded by ``params.seed`` and the pair's index only."""
    out = np.empty((len(REGION_PAIRS), params.candidates - 1, 6))
    for n in range(len(REGION_PAIRS)):
        rng = np.random.default_rng(np.random.SeedSequence([params.seed, 7919, n]))
        out[n] = random_controls(rng, params.candidates - 1)
    if params.controls == "shared_offset":
        out -= 0.5 * (JOINT_LOWER + JOINT_UPPER)  # uniform in +-half the joint ranges
    return out


def candidate_controls(
    params: PathTargetsParams, draws: np.ndarray, start: np.ndarray, goal: np.ndarray
) -> np.ndarray:
    """(candidates, 6) control points of one query in a shared mode: the straight line's
    midpoint first, then the pair's shared controls (or the midpoint plus the shared offsets)."""
    mid = 0.5 * (start + goal)
    rest = draws + mid if params.controls == "shared_offset" else draws
    return np.vstack([mid[None], rest])


def within_ranges(curves: np.ndarray) -> np.ndarray:
    """(K,) bool: which curves (K, T, 6) stay inside the joint ranges."""
    return ((curves >= JOINT_LOWER) & (curves <= JOINT_UPPER)).all(axis=(1, 2))


def greedy_cover(free: np.ndarray) -> np.ndarray:
    """Per query (rows of ``free`` (Q, C)) the chosen candidate, or -1 where none is free: the
    candidate free for most of the still unassigned queries first (ties: the lowest index), so
    that as many queries as possible share a control point."""
    choice = np.full(len(free), -1, dtype=np.int64)
    open_ = np.ones(len(free), dtype=bool)
    while True:
        counts = (free & open_[:, None]).sum(axis=0)
        j = int(np.argmax(counts)) if counts.size else 0
        if counts.size == 0 or counts[j] == 0:
            return choice
        take = open_ & free[:, j]
        choice[take] = j
        open_ &= ~take


def distillation_targets(
    params: PathTargetsParams, scene: Scene | None = None
) -> tuple[dict, dict]:
    """The ``path_targets`` stage: region-to-region queries on the *training* conditions (drawn
    like the ``queries`` stage's, with seeds ``params.seed + r`` for ``r < params.rounds``, so
    they differ from Table 1's train queries), each answered by its shortest free curve
    (``controls: random``) or by the greedy cover of its region pair's shared candidates.

    Returns the arrays of ``data/path_targets.npz`` — ``condition_index`` (P,), ``start`` and
    ``goal`` (P, 6) radians, ``targets`` (P, points, 6) radians at t = j / (points - 1) — and a
    metrics dict (queries tried, targets found; in a shared mode the control points used)."""
    scene = scene or Scene()
    shared = params.controls != "random"
    draws = shared_draws(params) if shared else None
    rows: dict[str, list] = {"condition_index": [], "start": [], "goal": [], "targets": []}
    pairs: list[int] = []
    frees: list[np.ndarray] = []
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
            start, goal = queries.start[q], queries.goal[q]
            if shared:
                n = pair_index(str(queries.start_region[q]), str(queries.goal_region[q]))
                curves = quadratic_bezier(
                    start, candidate_controls(params, draws[n], start, goal), goal, params.steps
                )
                free = within_ranges(curves)
                free[free] = free_curves(scene, curves[free])
                pairs.append(n)
                frees.append(free)
                curve = None  # chosen below, once every query of the pair is checked
            else:
                rng = np.random.default_rng(
                    np.random.SeedSequence([params.seed, r, int(queries.condition_index[q]), q])
                )
                curve = shortest_free_curve(
                    scene, start, goal, rng, params.candidates, params.steps
                )
                if curve is None:
                    continue
            rows["condition_index"].append(int(queries.condition_index[q]))
            rows["start"].append(start)
            rows["goal"].append(goal)
            rows["targets"].append(None if curve is None else curve[pick])
    metrics: dict = {}
    if shared:
        rows, metrics = _shared_targets(params, draws, rows, np.array(pairs), frees, pick)
    arrays = {
        "condition_index": np.array(rows["condition_index"], dtype=np.int64),
        "start": np.array(rows["start"], dtype=float).reshape(-1, 6),
        "goal": np.array(rows["goal"], dtype=float).reshape(-1, 6),
        "targets": np.array(rows["targets"], dtype=float).reshape(-1, params.points, 6),
    }
    found = len(arrays["condition_index"])
    out = {"queries": tried, "targets": found, "found_pct": 100 * found / max(1, tried)}
    return arrays, {**out, **metrics}


def _shared_targets(params, draws, rows, pairs, frees, pick) -> tuple[dict, dict]:
    """Choose every query's control point by the greedy cover of its pair; keep the queries
    that have one (in query order)."""
    free = np.array(frees, dtype=bool).reshape(len(pairs), params.candidates)
    choice = np.full(len(pairs), -1, dtype=np.int64)
    used, top = {}, {}
    for n in range(len(REGION_PAIRS)):
        members = np.flatnonzero(pairs == n)
        choice[members] = greedy_cover(free[members])
        chosen = choice[members][choice[members] >= 0]
        name = "-".join(REGION_PAIRS[n])
        used[name] = int(len(np.unique(chosen)))
        top[name] = float(100 * np.bincount(chosen).max() / len(chosen)) if len(chosen) else 0.0
    kept: dict[str, list] = {key: [] for key in rows}
    for q in np.flatnonzero(choice >= 0):
        start, goal = rows["start"][q], rows["goal"][q]
        control = candidate_controls(params, draws[pairs[q]], start, goal)[choice[q]]
        curve = quadratic_bezier(start, control[None], goal, params.steps)[0]
        kept["condition_index"].append(rows["condition_index"][q])
        kept["start"].append(start)
        kept["goal"].append(goal)
        kept["targets"].append(curve[pick])
    return kept, {"controls_used": used, "top_control_pct": top}
