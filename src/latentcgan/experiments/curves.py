"""Success with K candidate curves per query (issue 11): Table 1's K columns and the joint-space
baseline.

Test queries only. For a query (θ_s, θ_g) on condition c: z_s = E(θ_s, c), z_g = E(θ_g, c) and
K_max candidate latent paths of ``steps`` waypoints. Candidate 0 is Table 1's straight line
(``evaluation.latent_line``); candidate k >= 1 the quadratic Bézier curve from z_s through
control point c_k to z_g (``bezier.quadratic_bezier``), the control points from
``latent.candidate_controls(K_max, seed)``: uniform in the latent cube, the same for every query
and nested (the first K of the K_max are the K set). θ = G(z, c) at every waypoint, checked in
the query's condition.

A query's **first free** candidate is the lowest k none of whose ``steps`` postures collides
(None when no candidate is free). Every candidate has the same ends G(z_s), G(z_g), so at K:

- **collision-free at K**: first free < K;
- **success at K**: that, and both ends reconstruct within ``success_threshold`` (Table 1's
  rule, ``evaluation.success_rule``). K = 1 is Table 1's straight line.

**Joint space** (:class:`JointSpace`): the same with G = E = identity in scaled joints, i.e. the
straight joint-space line and the Bézier curves through the control points mapped from the cube
to the joint ranges (``scene.unscale_joints``); its ends are exact.

Cost: candidates go ``chunk`` at a time in index order. Per chunk, G on the coarse waypoints
(every ``coarse``-th and the last) of all of them and one check call; then G on the other
waypoints of those free there (``SURVIVOR_BATCH`` per G call), checked in index order up to the
first free one; the next chunk only when none was free. At worst (every candidate free at the
coarse waypoints, none in full) K_max x steps postures are decoded and checked per query
(64 x 200 = 12,800).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from latentcgan.config import CurvesParams
from latentcgan.errors import InputError
from latentcgan.experiments.evaluation import (
    JOINT_SPACE,
    LatentPlanner,
    latent_line,
    reconstruction_errors,
    success_rule,
)
from latentcgan.planning.bezier import quadratic_bezier
from latentcgan.planning.latent import candidate_controls
from latentcgan.world.queries import Queries
from latentcgan.world.scene import Condition, Scene, scale_joints, unscale_joints

#: Coarse pass: every COARSE-th waypoint (and the last) of a chunk's candidates first.
COARSE = 10
#: Candidates free at the coarse waypoints get their other waypoints from G this many at a time
#: (in index order), so a free line does not pay for the whole chunk's curves.
SURVIVOR_BATCH = 4


class JointSpace:
    """G = E = identity in scaled joints: the joint-space baseline (its ends are exact)."""

    def encode(self, theta, depth) -> np.ndarray:
        return scale_joints(np.asarray(theta, dtype=float))

    def generate(self, z, depth) -> np.ndarray:
        return unscale_joints(np.clip(np.asarray(z, dtype=float), 0.0, 1.0))


def load_planner(name: str, models: str | Path = "models") -> LatentPlanner:
    """:class:`JointSpace` for ``joint_space``, else the trained ``models/<name>/model.pt``."""
    if name == JOINT_SPACE:
        return JointSpace()
    folder = Path(models)
    trained = sorted(p.parent.name for p in folder.glob("*/model.pt"))
    if name not in trained:
        raise InputError(
            f"variant {name!r}: expected {JOINT_SPACE} or a trained variant with "
            f"{folder}/<variant>/model.pt ({', '.join(trained) or 'none found'})"
        )
    from latentcgan.learning.models import load_model  # only the latent variants need it

    return load_model(folder / name / "model.pt")


def candidate_paths(z_start, z_goal, controls: np.ndarray, steps: int) -> np.ndarray:
    """Candidate latent paths (1 + len(controls), steps, 6), float64: 0 the straight line,
    k >= 1 the quadratic Bézier curve through ``controls[k - 1]``; all with ends z_start, z_goal."""
    z_start, z_goal = np.asarray(z_start, dtype=float), np.asarray(z_goal, dtype=float)
    line = latent_line(z_start, z_goal, steps)[None]  # (1, T, 6)
    if not len(controls):
        return line
    return np.concatenate([line, quadratic_bezier(z_start, controls, z_goal, steps)])


@dataclass(frozen=True)
class FirstFree:
    """The candidates of one query, checked up to the first collision-free one."""

    index: int | None
    """Lowest candidate index with no colliding posture; None when no candidate is free."""
    dense_index: int | None
    """Lowest candidate index also free under the dense check (no joint moving more than
    ``dense_step`` between checked postures); None when none is, or when not asked for."""
    ends: np.ndarray
    """(2, 6) the generated ends G(z_s), G(z_g) (radians), the same for every candidate."""
    decoded: int
    """Postures generated (G calls' rows)."""
    checked: int
    """Postures collision-checked."""


def _decode(model: LatentPlanner, z: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """G on latent waypoints (C, W, 6) in one call -> postures (C, W, 6) radians."""
    c, w, _ = z.shape
    return np.asarray(model.generate(z.reshape(-1, 6), depth)).reshape(c, w, 6)


def first_free(
    model: LatentPlanner,
    scene: Scene,
    depth: np.ndarray,
    latent: np.ndarray,
    chunk: int,
    coarse: int = COARSE,
    dense_step: float | None = None,
) -> FirstFree:
    """The first candidate of ``latent`` (K, T, 6) whose T generated postures are all free in
    the scene's condition (chunked, coarse waypoints first: see the module docstring); with
    ``dense_step``, the search goes on past it to the first candidate also densely free (a
    bent latent curve can take long joint steps between its T postures)."""
    k, t, _ = latent.shape
    head = np.unique(np.r_[np.arange(0, t, max(1, coarse)), t - 1])  # coarse waypoints
    rest = np.setdiff1d(np.arange(t), head)
    decoded = checked = 0
    ends = first = None
    for lo in range(0, k, chunk):
        part = latent[lo : lo + chunk]  # (C, T, 6)
        theta = _decode(model, part[:, head], depth)  # (C, H, 6)
        if ends is None:
            ends = theta[0, [0, -1]]
        hit = scene.collides(theta.reshape(-1, 6)).reshape(len(part), -1).any(axis=1)
        decoded += theta.size // 6
        checked += theta.size // 6
        alive = np.flatnonzero(~hit)
        if not len(alive):
            continue
        for b in range(0, len(alive), SURVIVOR_BATCH):
            batch = alive[b : b + SURVIVOR_BATCH]
            fine = _decode(model, part[batch][:, rest], depth) if len(rest) else None
            decoded += 0 if fine is None else fine.size // 6
            for i, a in enumerate(batch):
                checked += len(rest)
                if fine is not None and scene.collides(fine[i]).any():
                    continue
                first = lo + int(a) if first is None else first
                if dense_step is None:
                    return FirstFree(first, None, ends, decoded, checked)
                path = np.empty((t, 6))
                path[head] = theta[a]
                if fine is not None:
                    path[rest] = fine[i]
                if scene.path_is_free(path, dense_step):
                    return FirstFree(first, lo + int(a), ends, decoded, checked)
    return FirstFree(first, None, ends, decoded, checked)


@dataclass(frozen=True)
class QueryCurves:
    """One query's first free candidate and its (shared) reconstruction errors."""

    query: int  # row in the Queries
    condition_index: int
    first_free: int | None
    start_error: float  # m, flange of G(E(start)) vs start
    goal_error: float
    decoded: int
    checked: int
    first_dense_free: int | None = None  # also free under the dense check (when asked for)


def query_curves(
    model: LatentPlanner,
    scene: Scene,
    queries: Queries,
    depth: np.ndarray,
    params: CurvesParams,
    progress: Callable[[int], object] | None = None,
    dense_step: float | None = None,
) -> list[QueryCurves]:
    """First free of the max(params.candidates) candidates for every query of ``queries``
    (and, with ``dense_step``, the first densely free one); ``depth[i]`` is the image of grid
    condition i. One E call per condition; ``progress(1)`` after each query."""
    controls = candidate_controls(max(params.candidates), params.seed)
    out: list[QueryCurves] = []
    order = np.arange(len(queries))
    for ci in dict.fromkeys(queries.condition_index.tolist()):  # grid order, each once
        rows = order[queries.condition_index == ci]
        scene.set_condition(Condition(*map(float, queries.condition[rows[0]])))
        ends = np.concatenate([queries.start[rows], queries.goal[rows]])
        z = np.asarray(model.encode(ends, depth[ci]))  # (2Q, 6)
        for n, row in enumerate(rows):
            latent = candidate_paths(z[n], z[len(rows) + n], controls, params.steps)
            found = first_free(model, scene, depth[ci], latent, params.chunk, dense_step=dense_step)
            start_error, goal_error = reconstruction_errors(
                scene, queries.start[row], queries.goal[row], *found.ends
            )
            out.append(
                QueryCurves(
                    int(row),
                    int(ci),
                    found.index,
                    start_error,
                    goal_error,
                    found.decoded,
                    found.checked,
                    found.dense_index,
                )
            )
            if progress is not None:
                progress(1)
    return sorted(out, key=lambda r: r.query)


def _pct(count: int, n: int) -> float | None:
    return round(100.0 * count / n, 1) if n else None


def summarize_curves(
    results: list[QueryCurves], candidates, threshold: float, steps: int, dense: bool = False
) -> dict:
    """Success and collision-free counts at K = 1 and each K of ``candidates`` (``dense``: also
    the successes densely free, from ``first_dense_free``), the per-query first free index, and
    the work done (postures decoded and checked per query)."""
    n = len(results)
    at_k = {}
    for k in sorted({1, *candidates}):
        verdicts = [
            success_rule(
                np.array([r.first_free is None or r.first_free >= k]),
                r.start_error,
                r.goal_error,
                threshold,
            )
            for r in results
        ]
        success = sum(s for s, _ in verdicts)
        free = sum(f for _, f in verdicts)
        at_k[str(k)] = {
            "success": success,
            "success_pct": _pct(success, n),
            "collision_free": free,
            "collision_free_pct": _pct(free, n),
        }
        if dense:
            ok = sum(
                r.first_dense_free is not None
                and r.first_dense_free < k
                and max(r.start_error, r.goal_error) < threshold
                for r in results
            )
            at_k[str(k)].update(dense_success=ok, dense_success_pct=_pct(ok, n))
    reached = [r.start_error < threshold and r.goal_error < threshold for r in results]
    decoded = np.array([r.decoded for r in results])
    checked = np.array([r.checked for r in results])
    first = [r.first_free for r in results]
    return {
        "n": n,
        "at_k": at_k,
        "reached": sum(reached),
        "reached_pct": _pct(sum(reached), n),
        "first_free_line": sum(f == 0 for f in first),
        "first_free_curve": sum(f is not None and f > 0 for f in first),
        "first_free_none": sum(f is None for f in first),
        "work": {
            "worst_case_postures_per_query": max(candidates) * steps,
            "postures_decoded": int(decoded.sum()),
            "postures_decoded_per_query_mean": round(float(decoded.mean()), 1) if n else None,
            "postures_decoded_per_query_max": int(decoded.max()) if n else None,
            "postures_checked": int(checked.sum()),
            "postures_checked_per_query_mean": round(float(checked.mean()), 1) if n else None,
            "postures_checked_per_query_max": int(checked.max()) if n else None,
        },
        "per_query": {
            "query": [r.query for r in results],
            "condition_index": [r.condition_index for r in results],
            "first_free": first,
            **({"first_dense_free": [r.first_dense_free for r in results]} if dense else {}),
            "reached": reached,
        },
    }


def evaluate_curves(
    model: LatentPlanner,
    queries: Queries,
    depth: np.ndarray,
    params: CurvesParams,
    threshold: float,
    scene: Scene | None = None,
    progress: Callable[[int], object] | None = None,
    dense_step: float | None = None,
) -> dict:
    """The metrics of ``metrics/curves/<name>.json`` on the test split of ``queries``
    (``per_query.query``: rows of ``queries``; ``dense_step``: also the densely free successes,
    no joint moving more than that between checked postures); ``seconds`` is wall clock."""
    scene = scene or Scene()
    t0 = time.perf_counter()
    rows = np.flatnonzero(queries.split == "test")
    results = query_curves(model, scene, queries.select(rows), depth, params, progress, dense_step)
    results = [QueryCurves(**{**r.__dict__, "query": int(rows[r.query])}) for r in results]
    metrics = {
        "split": "test",
        **summarize_curves(
            results, params.candidates, threshold, params.steps, dense_step is not None
        ),
        "params": {
            "candidates": sorted(set(params.candidates)),
            "seed": params.seed,
            "steps": params.steps,
            "chunk": params.chunk,
            "coarse": COARSE,
            "success_threshold_m": threshold,
            "dense_max_step_rad": dense_step,
        },
        "seconds": {"total": round(time.perf_counter() - t0, 2)},
    }
    return metrics
