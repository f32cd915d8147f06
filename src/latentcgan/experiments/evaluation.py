"""Straight-line planning in the latent space and the paper's Table 1 (SPEC §4).

For a query (θ_s, θ_g) on condition c: z_s = E(θ_s, c), z_g = E(θ_g, c), ``steps`` evenly spaced
z on the segment (both ends included), θ_t = G(z_t, c). The path's ends are therefore the
reconstructions G(E(θ_s, c), c) and G(E(θ_g, c), c) of the paper's success rule.

- **success**: none of the ``steps`` postures collides (self, floor/pedestal or shelf) **and**
  ‖FK(θ_rec) − FK(θ_target)‖ < ``success_threshold`` (5 cm, flange positions) at start and goal;
- **collision-free** (the paper's bracketed figure): none of the postures collides, whatever
  the reconstruction;
- **dense**: a collision-free path re-checked between its postures (no joint moves more than
  ``dense_max_step`` rad between checked postures); the paper checks only the 200.

**Wrong condition** (paper: −18.5 points): every test query is planned with the depth image of
another test condition, the one farthest from its own after scaling x, y and h by their grid
spans (ties: the lowest grid index); collisions are still checked in the true scene.

Any object with ``encode(theta (N, 6) rad, depth (60, 80)) -> z (N, 6)`` and
``generate(z, depth) -> theta`` works as the model (a trained :class:`models.LatentModel`, or the
identity oracle of the tests). One ``encode`` and one ``generate`` call per condition batch all
of its queries.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from latentcgan.config import EvaluateParams
from latentcgan.recording.episodes import EpisodeLogger, RecordType
from latentcgan.world.conditions import H_VALUES, X_VALUES, Y_VALUES, conditions
from latentcgan.world.queries import REGION_PAIRS, Queries
from latentcgan.world.scene import Condition, Scene

#: The paper's Table 1 (success %, bracketed = collision-free %) and the wrong-condition drop.
PAPER_TABLE1 = {
    "full": {"train": (72.7, 85.3), "test": (70.9, 89.4)},
    "no_map": {"train": (22.9, 24.2), "test": (15.8, 20.0)},
    "no_col": {"train": (17.6, 31.9), "test": (17.0, 32.1)},
}
PAPER_WRONG_CONDITION_DROP = -18.5
VARIANTS = ("full", "no_map", "no_col")
#: Table 1 labels; variants beyond the paper's (``variants`` in params.yaml) are labelled here
#: or by their name.
LABELS = {
    "full": "full",
    "no_map": "w/o L_map",
    "no_col": "w/o L_col",
    "full_pathdistill": "full + path distillation",
    "full_hardneg": "full + hard negatives",
    "flow_pathdistill": "flow G (E = G⁻¹) + path distillation",
    "joint_space": "joint space (G = E = identity)",
}
#: The joint-space baseline's name in ``metrics/curves/`` (experiments/curves.py).
JOINT_SPACE = "joint_space"


def ordered_variants(names) -> list[str]:
    """The paper's variants in its order, then any others (extensions) sorted by name."""
    names = set(names)
    return [v for v in VARIANTS if v in names] + sorted(names - set(VARIANTS))


def variant_label(variant: str) -> str:
    return LABELS.get(variant, variant)


class LatentPlanner(Protocol):
    def encode(self, theta: np.ndarray, depth: np.ndarray) -> np.ndarray: ...

    def generate(self, z: np.ndarray, depth: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class Episode:
    """One planned query and its verdict."""

    query: int  # row in the Queries
    depth_condition_index: int  # grid index of the depth image given to G and E
    latent_path: np.ndarray  # (T, 6)
    joint_path: np.ndarray  # (T, 6) radians
    self_collision: np.ndarray  # (T,) bool
    env_collision: np.ndarray  # (T,) bool
    shelf_collision: np.ndarray  # (T,) bool
    clearance: np.ndarray  # (T,) signed robot-shelf distance, saturated at 0.15 m
    start_error: float  # m, flange of G(E(start)) vs start
    goal_error: float
    success: bool
    collision_free: bool
    dense_free: bool | None  # None unless collision_free
    max_joint_step: float  # rad, largest joint change between consecutive postures

    @property
    def colliding(self) -> np.ndarray:
        return self.self_collision | self.env_collision | self.shelf_collision


def latent_line(z_start: np.ndarray, z_goal: np.ndarray, steps: int) -> np.ndarray:
    """``steps`` evenly spaced points (steps, 6) from z_start to z_goal, both included."""
    t = np.linspace(0.0, 1.0, steps)[:, None]
    return (1.0 - t) * z_start + t * z_goal


def success_rule(
    colliding: np.ndarray, start_error: float, goal_error: float, threshold: float
) -> tuple[bool, bool]:
    """(success, collision_free) of a path: no colliding posture; both ends within threshold."""
    free = not bool(np.any(colliding))
    reached = bool(start_error < threshold and goal_error < threshold)
    return free and reached, free


def reconstruction_errors(
    scene: Scene, start: np.ndarray, goal: np.ndarray, first: np.ndarray, last: np.ndarray
) -> tuple[float, float]:
    """Flange position errors (m) of a generated path's ends ``first``, ``last`` (6,) against the
    query's ``start`` and ``goal`` (the reconstruction half of the success rule)."""
    flange = scene.flange_position(np.stack([start, goal, first, last]))
    start_error = float(np.linalg.norm(flange[2] - flange[0]))
    return start_error, float(np.linalg.norm(flange[3] - flange[1]))


def plan_lines(
    model: LatentPlanner,
    starts: np.ndarray,
    goals: np.ndarray,
    depth: np.ndarray,
    steps: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Latent paths and joint paths (Q, steps, 6) of Q queries sharing one condition image."""
    q = len(starts)
    z = np.asarray(model.encode(np.concatenate([starts, goals]), depth))  # (2Q, 6)
    latent = np.stack([latent_line(z[i], z[q + i], steps) for i in range(q)])  # (Q, T, 6)
    joints = np.asarray(model.generate(latent.reshape(-1, 6), depth)).reshape(q, steps, 6)
    return latent, joints


def judge_path(
    scene: Scene,
    query: int,
    depth_index: int,
    start: np.ndarray,
    goal: np.ndarray,
    latent: np.ndarray,
    joints: np.ndarray,
    params: EvaluateParams,
) -> Episode:
    """Check one planned path in the scene's (true) condition and apply the success rule."""
    r = scene.check(joints)
    start_error, goal_error = reconstruction_errors(scene, start, goal, joints[0], joints[-1])
    success, free = success_rule(r.collision, start_error, goal_error, params.success_threshold)
    dense = scene.path_is_free(joints, params.dense_max_step) if free else None
    return Episode(
        query=query,
        depth_condition_index=depth_index,
        latent_path=latent,
        joint_path=joints,
        self_collision=r.self_collision,
        env_collision=r.env_collision,
        shelf_collision=r.shelf_collision,
        clearance=r.clearance,
        start_error=start_error,
        goal_error=goal_error,
        success=success,
        collision_free=free,
        dense_free=dense,
        max_joint_step=float(np.abs(np.diff(joints, axis=0)).max()) if len(joints) > 1 else 0.0,
    )


def plan_queries(
    model: LatentPlanner,
    scene: Scene,
    queries: Queries,
    depth: np.ndarray,
    params: EvaluateParams,
    depth_pairing: dict[int, int] | None = None,
) -> list[Episode]:
    """Plan and judge every query; ``depth[i]`` is the image of grid condition i.

    ``depth_pairing`` maps a query's condition index to the index of the image to give G and E
    instead (the wrong-condition test); collisions are always checked in the query's condition.
    """
    episodes: list[Episode] = []
    order = np.arange(len(queries))
    for ci in dict.fromkeys(queries.condition_index.tolist()):  # grid order, each once
        rows = order[queries.condition_index == ci]
        di = depth_pairing[ci] if depth_pairing is not None else ci
        scene.set_condition(Condition(*map(float, queries.condition[rows[0]])))
        latent, joints = plan_lines(
            model, queries.start[rows], queries.goal[rows], depth[di], params.steps
        )
        for n, row in enumerate(rows):
            episodes.append(
                judge_path(
                    scene,
                    int(row),
                    int(di),
                    queries.start[row],
                    queries.goal[row],
                    latent[n],
                    joints[n],
                    params,
                )
            )
    return sorted(episodes, key=lambda e: e.query)


def wrong_condition_pairing() -> dict[int, int]:
    """Test condition grid index -> grid index of the farthest other test condition (scaled)."""
    items = conditions("test")
    span = np.array([np.ptp(X_VALUES), np.ptp(Y_VALUES), np.ptp(H_VALUES)])
    values = np.array([g.condition.as_array() for g in items]) / span
    dist = np.linalg.norm(values[:, None] - values[None], axis=-1)
    far = np.argmax(np.round(dist, 9), axis=1)  # first maximum = lowest grid index
    return {items[a].index: items[int(b)].index for a, b in enumerate(far)}


def _pct(count: int, n: int) -> float | None:
    return round(100.0 * count / n, 1) if n else None


def summarize(episodes: list[Episode], threshold: float = 0.05) -> dict:
    """Counts and percentages of one set of episodes (a split, or the wrong-condition test)."""
    n = len(episodes)
    success = sum(e.success for e in episodes)
    free = sum(e.collision_free for e in episodes)
    dense_success = sum(bool(e.dense_free) for e in episodes if e.success)
    dense_free = sum(bool(e.dense_free) for e in episodes if e.collision_free)
    errors = np.array([[e.start_error, e.goal_error] for e in episodes]).reshape(-1, 2)
    reached = sum(e.start_error < threshold and e.goal_error < threshold for e in episodes)
    # G only sees [0, 1]^6 (LatentModel.generate clamps z): codes outside it cannot reconstruct
    ends = [e.latent_path[[0, -1]] for e in episodes]
    outside = sum(int(((z < 0) | (z > 1)).any(axis=1).sum()) for z in ends)
    return {
        "n": n,
        "success": success,
        "success_pct": _pct(success, n),
        "collision_free": free,
        "collision_free_pct": _pct(free, n),
        "reached": reached,
        "reached_pct": _pct(reached, n),
        "dense_free_of_success": dense_success,
        "dense_free_of_success_pct": _pct(dense_success, success),
        "dense_free_of_collision_free": dense_free,
        "codes_outside_cube_pct": _pct(outside, 2 * n),
        "paths_with_self_collision": sum(bool(e.self_collision.any()) for e in episodes),
        "paths_with_env_collision": sum(bool(e.env_collision.any()) for e in episodes),
        "paths_with_shelf_collision": sum(bool(e.shelf_collision.any()) for e in episodes),
        "reconstruction_error_median_m": round(float(np.median(errors)), 4) if n else None,
        "reconstruction_error_mean_m": round(float(errors.mean()), 4) if n else None,
        "max_joint_step_median_rad": (
            round(float(np.median([e.max_joint_step for e in episodes])), 4) if n else None
        ),
    }


def evaluate_model(
    model: LatentPlanner,
    queries: Queries,
    depth: np.ndarray,
    params: EvaluateParams,
    scene: Scene | None = None,
) -> tuple[dict, list[Episode], list[Episode]]:
    """Table-1 metrics of one model on every split of ``queries``, plus the wrong-condition test.

    Returns (metrics, matched episodes (one per query), wrong-condition episodes (test queries)).
    """
    scene = scene or Scene()
    t0 = time.perf_counter()
    episodes = plan_queries(model, scene, queries, depth, params)
    t_plan = time.perf_counter() - t0
    metrics: dict = {"splits": {}}
    for split in dict.fromkeys(queries.split.tolist()):
        chosen = [e for e in episodes if queries.split[e.query] == split]
        metrics["splits"][split] = summarize(chosen, params.success_threshold)
        metrics["splits"][split]["by_region_pair"] = by_region_pair(queries, chosen)
    wrong: list[Episode] = []
    test = queries.split == "test"
    if params.wrong_condition and test.any():
        pairing = wrong_condition_pairing()
        rows = np.flatnonzero(test)
        sub = queries.select(rows)
        wrong = [
            _reindex(e, int(rows[e.query]))
            for e in plan_queries(model, scene, sub, depth, params, pairing)
        ]
        w = summarize(wrong, params.success_threshold)
        matched = {e.query: e.success for e in episodes}
        lost = sum(matched[e.query] and not e.success for e in wrong)
        gained = sum(e.success and not matched[e.query] for e in wrong)
        metrics["wrong_condition"] = {
            **w,
            "matched_success_pct": metrics["splits"]["test"]["success_pct"],
            "drop_points": round(100.0 * (gained - lost) / len(wrong), 1),
            "lost": lost,
            "gained": gained,
            "paper_drop_points": PAPER_WRONG_CONDITION_DROP,
            "pairing": "farthest other test condition in (x, y, h) scaled by the grid spans",
        }
    metrics["seconds"] = {
        "plan_and_check": round(t_plan, 2),
        "total": round(time.perf_counter() - t0, 2),
    }
    metrics["params"] = {
        "steps": params.steps,
        "success_threshold_m": params.success_threshold,
        "dense_max_step_rad": params.dense_max_step,
    }
    return metrics, episodes, wrong


#: the unordered region pairs' names, "left-right", ..., "upper-bottom" (REGION_PAIRS order)
PAIR_NAMES = tuple("-".join(p) for p in REGION_PAIRS)


def pair_name(a: str, b: str) -> str:
    """The name in :data:`PAIR_NAMES` of the unordered pair of regions ``a``, ``b``."""
    for pair, name in zip(REGION_PAIRS, PAIR_NAMES, strict=True):
        if {a, b} == set(pair):
            return name
    raise ValueError(f"no region pair {a!r}, {b!r}")


def by_region_pair(queries: Queries, episodes: list[Episode]) -> dict[str, dict]:
    """Success per unordered region pair of the episodes' queries: ``{pair: {"n", "success",
    "success_pct"}}`` in ``PAIR_NAMES`` order (pairs without a query left out)."""
    counts = {name: [0, 0] for name in PAIR_NAMES}
    for e in episodes:
        name = pair_name(str(queries.start_region[e.query]), str(queries.goal_region[e.query]))
        counts[name][0] += 1
        counts[name][1] += bool(e.success)
    return {
        name: {"n": n, "success": s, "success_pct": _pct(s, n)}
        for name, (n, s) in counts.items()
        if n
    }


def _reindex(e: Episode, query: int) -> Episode:
    return Episode(**{**e.__dict__, "query": query})


# ------------------------------------------------------------------------------ episode logs
_POSTURE = {"type": "array", "items": {"type": "number"}, "minItems": 6, "maxItems": 6}
_PATH = {"type": "array", "items": _POSTURE}
_FLAGS = {"type": "array", "items": {"type": "boolean"}}
EPISODE_TYPES = (
    RecordType(
        "/evaluate/query",
        "latentcgan.evaluate.Query",
        {
            "description": "The planning query of an episode and the depth image it was given.",
            "properties": {
                "episode": {"type": "integer"},
                "mode": {"enum": ["matched", "wrong_condition"]},
                "query": {"type": "integer", "description": "row in data/queries.npz"},
                "split": {"type": "string"},
                "condition_index": {"type": "integer", "description": "grid index (true scene)"},
                "condition": {"type": "object", "description": "x, y, h in metres"},
                "depth_condition_index": {"type": "integer", "description": "image given to G/E"},
                "start": _POSTURE,
                "goal": _POSTURE,
                "start_region": {"type": "string"},
                "goal_region": {"type": "string"},
            },
        },
    ),
    RecordType(
        "/evaluate/path",
        "latentcgan.evaluate.Path",
        {
            "description": "The straight latent line and the joint path G generated from it.",
            "properties": {
                "episode": {"type": "integer"},
                "latent_path": _PATH,
                "joint_path": {**_PATH, "description": "radians"},
            },
        },
    ),
    RecordType(
        "/evaluate/collisions",
        "latentcgan.evaluate.Collisions",
        {
            "description": "Per posture of the path: collision kinds and shelf clearance (m).",
            "properties": {
                "episode": {"type": "integer"},
                "self_collision": _FLAGS,
                "env_collision": _FLAGS,
                "shelf_collision": _FLAGS,
                "clearance": {"type": "array", "items": {"type": "number"}},
            },
        },
    ),
    RecordType(
        "/evaluate/result",
        "latentcgan.evaluate.Result",
        {
            "description": "Verdict: success = collision_free and both reconstruction errors "
            "below the threshold; dense_free only for collision-free paths.",
            "properties": {
                "episode": {"type": "integer"},
                "success": {"type": "boolean"},
                "collision_free": {"type": "boolean"},
                "dense_free": {"type": ["boolean", "null"]},
                "start_error": {"type": "number", "description": "m"},
                "goal_error": {"type": "number", "description": "m"},
                "colliding_postures": {"type": "integer"},
                "max_joint_step": {"type": "number", "description": "rad"},
            },
        },
    ),
)


def episode_records(queries: Queries, e: Episode, mode: str) -> dict[str, dict]:
    """Topic -> record of one episode (the episode number is added by the logger)."""
    q = e.query
    x, y, h = map(float, queries.condition[q])
    return {
        "/evaluate/query": {
            "mode": mode,
            "query": q,
            "split": str(queries.split[q]),
            "condition_index": int(queries.condition_index[q]),
            "condition": {"x": x, "y": y, "h": h},
            "depth_condition_index": e.depth_condition_index,
            "start": queries.start[q],
            "goal": queries.goal[q],
            "start_region": str(queries.start_region[q]),
            "goal_region": str(queries.goal_region[q]),
        },
        "/evaluate/path": {"latent_path": e.latent_path, "joint_path": e.joint_path},
        "/evaluate/collisions": {
            "self_collision": e.self_collision,
            "env_collision": e.env_collision,
            "shelf_collision": e.shelf_collision,
            "clearance": e.clearance,
        },
        "/evaluate/result": {
            "success": e.success,
            "collision_free": e.collision_free,
            "dense_free": e.dense_free,
            "start_error": e.start_error,
            "goal_error": e.goal_error,
            "colliding_postures": int(e.colliding.sum()),
            "max_joint_step": e.max_joint_step,
        },
    }


def log_episodes(
    path,
    queries: Queries,
    episodes: list[Episode],
    wrong: list[Episode],
    metadata: dict[str, dict],
) -> int:
    """Write every episode (matched first, then wrong-condition) to one MCAP log; return count."""
    with EpisodeLogger(path, EPISODE_TYPES, metadata) as log:
        n = 0
        for mode, items in (("matched", episodes), ("wrong_condition", wrong)):
            for e in items:
                for topic, record in episode_records(queries, e, mode).items():
                    log.log(topic, n, record)
                n += 1
    return n


def rerun_sample(episodes: list[Episode], n: int) -> list[Episode]:
    """Up to n episodes: alternately the next success and the next failure (query order)."""
    good = [e for e in episodes if e.success]
    bad = [e for e in episodes if not e.success]
    out: list[Episode] = []
    while len(out) < n and (good or bad):
        for pool in (good, bad):
            if pool and len(out) < n:
                out.append(pool.pop(0))
    return sorted(out, key=lambda e: e.query)


# --- reports/table1.md: the paper's Table 1 and wrong-condition figure beside ours -------------


def _cell(split: dict | None) -> str:
    if not split or split.get("n", 0) == 0:
        return "–"
    return f"{split['success_pct']:.1f} ({split['collision_free_pct']:.1f})"


def _paper(variant: str, split: str) -> str:
    pair = PAPER_TABLE1.get(variant, {}).get(split)
    return f"{pair[0]:.1f} ({pair[1]:.1f})" if pair else "–"


def _at_k(curves: dict | None, k: int) -> str:
    """Success % (collision-free %) at K candidates from a ``metrics/curves`` file, or –."""
    cell = (curves or {}).get("at_k", {}).get(str(k))
    if not cell or not curves.get("n"):
        return "–"
    return f"{cell['success_pct']:.1f} ({cell['collision_free_pct']:.1f})"


def table1_markdown(metrics: dict[str, dict], curves: dict[str, dict] | None = None) -> str:
    """Markdown report from ``{variant: metrics}`` (missing variants are left out) and, when
    given, ``{variant or joint_space: metrics/curves}``: the Test K columns and the joint-space
    row (without them the table has neither)."""
    variants = ordered_variants(metrics)
    curves = curves or {}
    ks = sorted({int(k) for c in curves.values() for k in c.get("at_k", {})} - {1})
    k_head = "".join(f" Test K = {k} |" for k in ks)
    out = [
        "# Table 1: straight-line planning in the latent space",
        "",
        "Success % (collision-free % in brackets): 200 postures on the straight line between",
        "E(start) and E(goal), none colliding, and flange reconstruction error < 5 cm at both",
        "ends. Queries: 3 per condition on the 138 train, 110 test and 247 unused (held-out, not",
        "in the paper) grid conditions; this run: " + _counts(metrics, variants) + ".",
        "Generated from `metrics/evaluate/<variant>.json`.",
        "",
        "| variant | Train (ours) | Train (paper) | Test (ours) | Test (paper) |"
        + k_head
        + " Held-out (ours) |",
        "|---|---|---|---|---|" + "---|" * len(ks) + "---|",
    ]
    for v in variants:
        s = metrics[v]["splits"]
        k_cells = "".join(f" {_at_k(curves.get(v), k)} |" for k in ks)
        out.append(
            f"| {variant_label(v)} | {_cell(s.get('train'))} | {_paper(v, 'train')} | "
            f"{_cell(s.get('test'))} | {_paper(v, 'test')} |{k_cells} {_cell(s.get('unused'))} |"
        )
    if JOINT_SPACE in curves:
        k_cells = "".join(f" {_at_k(curves[JOINT_SPACE], k)} |" for k in ks)
        out.append(
            f"| {variant_label(JOINT_SPACE)} | – | – | {_at_k(curves[JOINT_SPACE], 1)} | – |"
            f"{k_cells} – |"
        )
    if curves:
        out += ["", *_curves_note(curves, ks)]
    out += [
        "",
        "## Details (test split)",
        "",
        "| variant | queries | reached (both ends < 5 cm) % | median rec. error (cm) | "
        "E(start), E(goal) outside [0, 1]^6 % | successes free under the dense check | "
        "paths with self / env / shelf collision | model step |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for v in variants:
        t = metrics[v]["splits"].get("test")
        if not t:
            continue
        med = t["reconstruction_error_median_m"]
        dense = f"{t['dense_free_of_success']} / {t['success']}"
        kinds = (
            f"{t['paths_with_self_collision']} / {t['paths_with_env_collision']} / "
            f"{t['paths_with_shelf_collision']}"
        )
        out.append(
            f"| {variant_label(v)} | {t['n']} | {t['reached_pct']:.1f} | "
            f"{100 * med:.1f} | {t.get('codes_outside_cube_pct', '–')} | {dense} | {kinds} | "
            f"{metrics[v].get('model_step', '–')} |"
        )
    out += [
        "",
        "The paper checks only the 200 postures; the dense check re-checks the successful",
        "paths between them (no joint moves more than "
        f"{_dense_step(metrics, variants)} rad between checked postures).",
        "",
        "## By region pair (test split)",
        "",
        "Success % (queries) of the straight lines by the unordered pair of start and goal",
        "regions.",
        "",
        "| variant | " + " | ".join(PAIR_NAMES) + " |",
        "|---|" + "---|" * len(PAIR_NAMES),
    ]
    for v in variants:
        pairs = (metrics[v]["splits"].get("test") or {}).get("by_region_pair")
        if not pairs:
            continue
        cells = [
            f"{pairs[p]['success_pct']:.1f} ({pairs[p]['n']})" if p in pairs else "–"
            for p in PAIR_NAMES
        ]
        out.append(f"| {variant_label(v)} | " + " | ".join(cells) + " |")
    out += [
        "",
        "## Wrong condition",
        "",
        "Every test query planned with the depth image of the farthest other test condition",
        "(x, y, h scaled by the grid spans); collisions checked in the true scene.",
        "",
        "| variant | test success % (matched) | success % (wrong image) | "
        "successes lost / gained | drop (points) | paper drop |",
        "|---|---|---|---|---|---|",
    ]
    for v in variants:
        w = metrics[v].get("wrong_condition")
        if not w:
            continue
        paper = f"{PAPER_WRONG_CONDITION_DROP:+.1f}" if v == "full" else "–"
        out.append(
            f"| {variant_label(v)} | {w['matched_success_pct']:.1f} | {w['success_pct']:.1f} | "
            f"{w.get('lost', '–')} / {w.get('gained', '–')} | {w['drop_points']:+.1f} | {paper} |"
        )
    return "\n".join(out) + "\n"


def _curves_note(curves: dict[str, dict], ks: list[int]) -> list[str]:
    """The sentence under Table 1 on the K columns, and the candidates' details table."""
    p = next(iter(curves.values())).get("params", {})
    seed, steps = p.get("seed", "?"), p.get("steps", "?")
    cols = " / ".join(str(k) for k in ks) or "–"
    out = [
        f"Test K = {cols}: the same rule (success %, collision-free % in brackets) for the first",
        "collision-free of K candidates: the straight line and K − 1 quadratic Bézier curves in",
        "the latent space from E(start) through a control point to E(goal), control points",
        f"uniform in [0, 1]^6 (seed {seed}, the same for every query; each K set the first K of",
        f"the largest), each decoded by G at {steps} postures. Joint space: the same with",
        "G = E = identity in scaled joints (the straight joint-space line in the Test column,",
        "control points uniform in the joint ranges; exact ends). "
        "Generated from `metrics/curves/<name>.json`.",
        "",
        "The K columns count a candidate free when its postures are, as the paper's rule does; a",
        "bent latent curve can take long joint steps between them, so the next column re-checks",
        "densely (no joint moving more than the dense check's step between checked postures):",
        "the first candidate free both ways.",
        "",
        "| variant | test queries | first free: line / a curve / none | "
        f"success densely free, K = {cols} % | "
        "postures decoded per query, mean / max (worst case) |",
        "|---|---|---|---|---|",
    ]
    names = [v for v in ordered_variants(set(curves) - {JOINT_SPACE})]
    names += [JOINT_SPACE] if JOINT_SPACE in curves else []
    for v in names:
        c, w = curves[v], curves[v].get("work", {})
        out.append(
            f"| {variant_label(v)} | {c.get('n', '–')} | {c.get('first_free_line', '–')} / "
            f"{c.get('first_free_curve', '–')} / {c.get('first_free_none', '–')} | "
            f"{_dense_at_k(c, ks)} | "
            f"{w.get('postures_decoded_per_query_mean', '–')} / "
            f"{w.get('postures_decoded_per_query_max', '–')} "
            f"({w.get('worst_case_postures_per_query', '–')}) |"
        )
    return out


def _dense_at_k(curves: dict, ks: list[int]) -> str:
    cells = [(curves.get("at_k", {}).get(str(k)) or {}).get("dense_success_pct") for k in ks]
    return " / ".join("–" if c is None else f"{c:.1f}" for c in cells) or "–"


def _dense_step(metrics: dict, variants: list[str]) -> str:
    for v in variants:
        step = metrics[v].get("params", {}).get("dense_max_step_rad")
        if step is not None:
            return f"{step}"
    return "?"


def _counts(metrics: dict, variants: list[str]) -> str:
    if not variants:
        return "no metrics"
    splits = metrics[variants[0]]["splits"]
    names = {"train": "train", "test": "test", "unused": "held-out"}
    return ", ".join(f"{splits[k]['n']} {names[k]}" for k in names if k in splits)
