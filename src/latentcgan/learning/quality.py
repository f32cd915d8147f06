"""Quick quality figures of a model on held-out conditions (issue 3, item 6):

(a) colliding fraction of G(z, c) for uniform z, by kind, beside the base rate of uniform postures;
(b) flange reconstruction error ||FK(G(E(theta, c), c)) - FK(theta)|| for start/goal postures
    (flange in a region of ``regions.py``, >= 5 cm from obstacles): median and fraction < 5 cm;
(c) straight-line success on one query per condition (200 latent steps; every posture free and
    both ends reconstructed within 5 cm), and the collision-free fraction whatever the ends;
(d) the mean fraction of colliding postures along those lines.

Plus the E∘G and G∘E errors of uniform codes and free uniform postures. This is the training
stage's validation and the quick score of the tuning experiments; the paper's Table 1 (three
queries per condition, dense path checks) is the ``evaluate`` stage's job. Lines are checked at
their 200 postures only (no dense check between them): a quick, slightly optimistic figure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from latentcgan.world.conditions import GridCondition
from latentcgan.world.regions import REGIONS, SamplerLimits, sample_region_postures
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER, Scene

#: Reconstruction threshold (m) of a successful endpoint (paper, eq. distance: 5 cm).
EPSILON = 0.05
LINE_STEPS = 200
#: The 6 unordered region pairs; condition n's query uses pair n mod 6.
PAIRS = tuple((a, b) for i, a in enumerate(REGIONS) for b in REGIONS[i + 1 :])


@dataclass(frozen=True)
class QualitySet:
    """Fixed inputs of the quality figures for a list of conditions (deterministic per seed)."""

    items: tuple[GridCondition, ...]
    depth: np.ndarray  # (n, 60, 80)
    z: np.ndarray  # (n, S, 6) uniform latent codes
    uniform: np.ndarray  # (n, S, 6) uniform postures, radians (base rate, G∘E on free ones)
    region_postures: np.ndarray  # (n, P, 6) start/goal postures, radians (P = 2 per region)
    region_codes: np.ndarray  # (P,) index into REGIONS of each column
    query: np.ndarray  # (n, 2) columns of region_postures used as start and goal


def build_quality_set(
    items: list[GridCondition],
    depth: np.ndarray,
    samples: int = 256,
    per_region: int = 2,
    seed: int = 0,
    scene: Scene | None = None,
) -> QualitySet:
    """Sample the fixed codes, uniform postures and start/goal postures of ``items``.

    ``depth`` (n, 60, 80) are the items' condition images (same order).
    """
    scene = scene or Scene(items[0].condition)
    rng = np.random.default_rng(seed)
    n = len(items)
    z = rng.uniform(0.0, 1.0, size=(n, samples, 6))
    uniform = rng.uniform(JOINT_LOWER, JOINT_UPPER, size=(n, samples, 6))
    names = [r for r in REGIONS for _ in range(per_region)]
    codes = np.array([REGIONS.index(r) for r in names])
    region = np.empty((n, len(names), 6))
    query = np.empty((n, 2), dtype=np.int64)
    limits = SamplerLimits()
    for i, item in enumerate(items):
        scene.set_condition(item.condition)
        region[i] = sample_region_postures(scene, names, rng, limits)
        a, b = PAIRS[i % len(PAIRS)]
        query[i] = (names.index(a), names.index(b))  # first posture of each region
    return QualitySet(tuple(items), np.asarray(depth, np.float32), z, uniform, region, codes, query)


def evaluate_quality(
    model, qset: QualitySet, scene: Scene | None = None, dense_step: float | None = None
) -> dict[str, float]:
    """The (a)-(d) figures of ``model`` (anything with numpy ``encode``/``generate``);
    ``dense_step`` (rad) adds ``c/dense_success``: (c)'s success with the line also free at
    every posture of the dense check at that joint step."""
    scene = scene or Scene(qset.items[0].condition)
    kinds = ("self", "env", "shelf", "any")
    gen_col = {k: [] for k in kinds}
    base_col = {k: [] for k in kinds}
    eg_err, ge_rad, ge_cm = [], [], []
    region_err = []
    line_ok, line_free, line_col_frac, dense_ok = [], [], [], []
    for i, item in enumerate(qset.items):
        scene.set_condition(item.condition)
        depth = qset.depth[i]
        # (a) generated vs uniform postures
        theta = model.generate(qset.z[i], depth)
        r = scene.check(theta)
        for k, v in zip(kinds, _kinds(r), strict=True):
            gen_col[k].append(v.mean())
        base = scene.check(qset.uniform[i])
        for k, v in zip(kinds, _kinds(base), strict=True):
            base_col[k].append(v.mean())
        # E∘G on codes, G∘E on free uniform postures
        eg_err.append(np.linalg.norm(model.encode(theta, depth) - np.clip(qset.z[i], 0, 1), axis=1))
        free = qset.uniform[i][~base.collision]
        if len(free):
            rec = model.generate(model.encode(free, depth), depth)
            ge_rad.append(np.linalg.norm(rec - free, axis=1))
            ge_cm.append(_flange_error(scene, free, rec) * 100)
        # (b) start/goal postures
        post = qset.region_postures[i]
        z_post = model.encode(post, depth)
        rec = model.generate(z_post, depth)
        err = _flange_error(scene, post, rec)
        region_err.append(err)
        # (c), (d) one straight latent line
        s, g = qset.query[i]
        t = np.linspace(0.0, 1.0, LINE_STEPS)[:, None]
        path = model.generate(z_post[s] + t * (z_post[g] - z_post[s]), depth)
        col = scene.collides(path)
        line_col_frac.append(col.mean())
        line_free.append(not col.any())
        line_ok.append(not col.any() and err[s] < EPSILON and err[g] < EPSILON)
        if dense_step is not None:
            dense_ok.append(line_ok[-1] and scene.path_first_collision(path, dense_step) is None)
    region_err = np.stack(region_err)  # (n, P)
    out = {}
    for k in kinds:
        out[f"a/generated_{k}"] = float(np.mean(gen_col[k]))
        out[f"a/uniform_{k}"] = float(np.mean(base_col[k]))
    out["b/median_cm"] = float(np.median(region_err) * 100)
    out["b/under_5cm"] = float(np.mean(region_err < EPSILON))
    for code, name in enumerate(REGIONS):
        cols = qset.region_codes == code
        out[f"b/median_cm_{name}"] = float(np.median(region_err[:, cols]) * 100)
    out["c/success"] = float(np.mean(line_ok))
    out["c/collision_free"] = float(np.mean(line_free))
    if dense_step is not None:
        out["c/dense_success"] = float(np.mean(dense_ok))
    out["d/line_colliding_fraction"] = float(np.mean(line_col_frac))
    out["rec/eg_latent"] = float(np.mean(np.concatenate(eg_err)))
    if ge_rad:
        out["rec/ge_rad"] = float(np.mean(np.concatenate(ge_rad)))
        out["rec/ge_flange_cm_median"] = float(np.median(np.concatenate(ge_cm)))
    out["conditions"] = len(qset.items)
    return out


def _kinds(r) -> tuple[np.ndarray, ...]:
    return r.self_collision, r.env_collision, r.shelf_collision, r.collision


def _flange_error(scene: Scene, theta: np.ndarray, rec: np.ndarray) -> np.ndarray:
    return np.linalg.norm(scene.flange_position(rec) - scene.flange_position(theta), axis=1)
