"""Planning queries: start/goal postures in two different regions per grid condition (SPEC §4).

How they are drawn (paper §Evaluation of Adaptability: 3 paths per condition): for each grid
condition, a generator seeded with ``SeedSequence([seed, grid index])`` picks ``per_condition``
distinct unordered pairs out of the 6 pairs of the 4 regions (without replacement), orients each
pair at random (which region is the start), then draws the start and goal postures with
:func:`latentcgan.world.regions.sample_region_postures` (flange in the region, >= 5 cm to the shelf,
floor and pedestal, >= 2 cm between links). A condition's queries depend only on the seed and its
grid index, so limiting the number of conditions (tiny profile) keeps the others unchanged.

``data/queries.npz`` (one row per query, conditions in grid order, splits as listed in params):
``split`` (Q,) str, ``condition_index`` (Q,) int64 grid index, ``condition`` (Q, 3) x, y, h (m),
``query_index`` (Q,) int64 0..per_condition-1 within the condition, ``start``/``goal`` (Q, 6)
radians, ``start_region``/``goal_region`` (Q,) str (names of ``regions.REGIONS``).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from latentcgan.config import QueriesParams
from latentcgan.errors import InputError
from latentcgan.files import load_npz, save_npz
from latentcgan.world.conditions import GridCondition, conditions
from latentcgan.world.regions import REGIONS, SamplerLimits, sample_region_postures
from latentcgan.world.scene import Scene

#: The 6 unordered pairs of different regions, in a fixed order.
REGION_PAIRS = tuple(itertools.combinations(REGIONS, 2))
FIELDS = (
    "split",
    "condition_index",
    "condition",
    "query_index",
    "start",
    "goal",
    "start_region",
    "goal_region",
)


@dataclass(frozen=True)
class Queries:
    """All queries as arrays (see the module docstring for the fields)."""

    split: np.ndarray
    condition_index: np.ndarray
    condition: np.ndarray
    query_index: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    start_region: np.ndarray
    goal_region: np.ndarray

    def __len__(self) -> int:
        return len(self.split)

    def select(self, mask: np.ndarray) -> Queries:
        """The queries where ``mask`` (Q,) is true (or at integer indices)."""
        return Queries(**{f: getattr(self, f)[mask] for f in FIELDS})

    def of_split(self, split: str) -> Queries:
        return self.select(self.split == split)


def limits_of(params: QueriesParams) -> SamplerLimits:
    return SamplerLimits(
        obstacle_margin=params.obstacle_margin,
        self_margin=params.self_margin,
        max_samples=params.max_samples,
        batch=params.batch,
    )


def condition_queries(
    scene: Scene, grid_condition: GridCondition, params: QueriesParams
) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """(start region, goal region, start, goal) of one condition's queries; seeded by its index."""
    rng = np.random.default_rng(np.random.SeedSequence([params.seed, grid_condition.index]))
    picks = rng.choice(len(REGION_PAIRS), size=params.per_condition, replace=False)
    flips = rng.random(params.per_condition) < 0.5
    pairs = [
        (REGION_PAIRS[p][1], REGION_PAIRS[p][0]) if f else REGION_PAIRS[p]
        for p, f in zip(picks, flips, strict=True)
    ]
    scene.set_condition(grid_condition.condition)
    wanted = [r for pair in pairs for r in pair]
    postures = sample_region_postures(scene, wanted, rng, limits_of(params))
    return [(a, b, postures[2 * n], postures[2 * n + 1]) for n, (a, b) in enumerate(pairs)]


def make_queries(params: QueriesParams, scene: Scene | None = None) -> tuple[Queries, dict]:
    """Draw the queries of every configured split; return them and a small metrics dict."""
    scene = scene or Scene()
    rows: dict[str, list] = {f: [] for f in FIELDS}
    counts = {}
    t0 = time.perf_counter()
    for split in params.splits:
        items = conditions(split)
        if params.max_conditions is not None:
            items = items[: params.max_conditions]
        counts[split] = {"conditions": len(items), "queries": len(items) * params.per_condition}
        for g in items:
            for q, (a, b, start, goal) in enumerate(condition_queries(scene, g, params)):
                rows["split"].append(split)
                rows["condition_index"].append(g.index)
                rows["condition"].append(g.condition.as_array())
                rows["query_index"].append(q)
                rows["start"].append(start)
                rows["goal"].append(goal)
                rows["start_region"].append(a)
                rows["goal_region"].append(b)
    queries = Queries(
        split=np.array(rows["split"], dtype=str),
        condition_index=np.array(rows["condition_index"], dtype=np.int64),
        condition=np.array(rows["condition"], dtype=float).reshape(-1, 3),
        query_index=np.array(rows["query_index"], dtype=np.int64),
        start=np.array(rows["start"], dtype=float).reshape(-1, 6),
        goal=np.array(rows["goal"], dtype=float).reshape(-1, 6),
        start_region=np.array(rows["start_region"], dtype=str),
        goal_region=np.array(rows["goal_region"], dtype=str),
    )
    pairs = {}
    for a, b in zip(queries.start_region, queries.goal_region, strict=True):
        key = "-".join(sorted((str(a), str(b))))
        pairs[key] = pairs.get(key, 0) + 1
    metrics = {
        "splits": counts,
        "total": len(queries),
        "region_pairs": dict(sorted(pairs.items())),
        "seconds": round(time.perf_counter() - t0, 2),
    }
    return queries, metrics


def save_queries(path, queries: Queries) -> None:
    save_npz(path, **{f: getattr(queries, f) for f in FIELDS})


def load_queries(path) -> Queries:
    """Read ``data/queries.npz``; :class:`InputError` naming a missing field."""
    arrays = load_npz(path)
    missing = [f for f in FIELDS if f not in arrays]
    if missing:
        raise InputError(f"{path}: missing query field(s) {', '.join(missing)}")
    return Queries(**{f: arrays[f] for f in FIELDS})
