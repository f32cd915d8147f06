"""Training of G, E, D (paper §Method): alternating D and G/E Adam steps, seeded and resumable.

One step:
1. draw ``conditions_per_batch`` training conditions and, for each, free and colliding
   (posture, condition) pairs from the dataset, plus uniform codes z (some on latent lines
   between encoded region postures when ``line_fraction`` > 0);
2. D step on -(lambda_GAN L_GAN + lambda_col L_col) (``losses.discriminator_loss``);
3. G/E step on lambda_GAN L_GAN(G) + lambda_rec L_rec + lambda_map L_map (+ the extension
   lambda_line x classifier collision penalty on line points), with the clearance switch;
4. the extension's collision classifier (same architecture as D) on the labels, when used.

Condition features are computed once per network and step for the K distinct images.

Outputs per variant: ``models/<variant>/model.pt`` (self-describing), DVCLive curves in
``logs/train/<variant>/`` and ``metrics/train/<variant>.json`` (final validation, quality on the
test conditions, timing). ``checkpoints/<variant>/resume.pt`` (weights, optimisers, RNG states)
is written every ``checkpoint_every`` steps and deleted when the run completes; a rerun with the
same params and data resumes from it.

Best-snapshot selection (extension, issue 24; ``select_every`` > 0): ``select_conditions``
training conditions are held out of the training data (:func:`hold_out`); every
``select_every`` steps and at the end the straight-line success of ``select_queries`` queries on
each of them (``learning/quality.py``'s (c); ``select_metric: dense``: the line also densely
free; ``candidates``: the planner's candidate pass at K = 16 finds a densely free curve) is
measured, and model.pt is the networks at the best score (ties:
the earlier step). The in-training validation on test conditions only logs.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from latentcgan.config import ModelParams, TrainParams, from_mapping, to_dict
from latentcgan.errors import InputError
from latentcgan.files import atomic_path
from latentcgan.hardware import resolve_device
from latentcgan.learning import distributed, hard_negatives, losses
from latentcgan.learning.models import (
    Discriminator,
    LatentModel,
    build_networks,
    save_model,
)
from latentcgan.learning.quality import build_quality_set, evaluate_quality
from latentcgan.world.conditions import conditions
from latentcgan.world.dataset import Dataset
from latentcgan.world.regions import region_boxes
from latentcgan.world.scene import Condition, Scene, scale_joints

VARIANTS = ("full", "no_map", "no_col")
#: Start/goal postures keep this distance to the shelf and the floor (paper: 5 cm).
ENDPOINT_CLEARANCE = 0.05
#: A free posture counts as "near a region" when its flange is within this of a region box (m).
REGION_NEAR = 0.05
#: Best-snapshot selection (issue 24): the TrainParams keys, the seed of its quality set (the
#: validation's is 1, the final quality's 2) and its uniform z per query (figure (a), unused).
SELECTION_KEYS = ("select_every", "select_conditions", "select_queries", "select_metric")
#: ``select_metric: dense``: the dense check's joint step (rad), the planner's
SELECT_DENSE_STEP = 0.01
#: ``select_metric: candidates``: K of the planner's candidate pass (plan.candidates)
SELECT_CANDIDATES = 16
SELECT_SEED = 3
SELECT_SAMPLES = 8


def variant_params(
    params: TrainParams, variant: str, extensions: dict[str, dict] | None = None
) -> TrainParams:
    """The params a variant trains with: ``no_map`` sets lambda_map = 0, ``no_col`` drops every
    use of the collision labels beyond choosing free postures (lambda_col = 0 and the extension's
    classifier penalty off); both run ``ablation_steps`` steps when set. A variant named in
    ``extensions`` (params.yaml ``variants``) is ``full`` with its train overrides."""
    extensions = extensions or {}
    if variant in extensions:
        overrides = {k: v for k, v in extensions[variant].items() if k != "model"}
        return dataclasses.replace(params, **overrides)
    if variant not in VARIANTS:
        known = ", ".join([*VARIANTS, *extensions])
        raise InputError(f"variant {variant!r}: expected one of {known}")
    if variant == "full":
        return params
    steps = params.ablation_steps or params.steps
    if variant == "no_map":
        return dataclasses.replace(params, steps=steps, lambda_map=0.0, lambda_map_final=None)
    return dataclasses.replace(
        params, steps=steps, lambda_col=0.0, lambda_col_shelf=0.0, lambda_line=0.0
    )


def variant_model_params(
    model_params: ModelParams, variant: str, extensions: dict[str, dict] | None = None
) -> ModelParams:
    """The network params a variant trains with: the ``model`` section, with the ``model:``
    overrides of an extension variant (params.yaml ``variants``) when it has some."""
    overrides = ((extensions or {}).get(variant) or {}).get("model") or {}
    if not overrides:
        return model_params
    return from_mapping(
        ModelParams, f"variants.{variant}.model", {**to_dict(model_params), **overrides}
    )


def recorded_params(params: TrainParams) -> dict:
    """``params`` as model.pt, the DVCLive params and the resume fingerprint record them: without
    the selection keys while selection is off, nor ``ema_decay`` while it is 0, so that such a
    run writes the bytes it wrote before those keys existed (issue 24)."""
    out = to_dict(params)
    if params.select_every == 0:
        for key in SELECTION_KEYS:
            del out[key]
    if params.ema_decay == 0:  # likewise (session 12)
        del out["ema_decay"]
    return out


# --------------------------------------------------------------------------------------- data
def selection_conditions(condition_index: np.ndarray, params: TrainParams) -> np.ndarray:
    """The grid indices of the training conditions held out for best-snapshot selection:
    ``select_conditions`` of the dataset's ``condition_index`` columns, evenly spaced (first and
    last included); empty while ``select_every`` is 0."""
    if params.select_every == 0:
        return np.zeros(0, dtype=np.int64)
    n = len(condition_index)
    if params.select_conditions >= n:
        raise InputError(
            f"params key train.select_conditions: expected fewer than the dataset's {n} "
            f"training conditions (some must be left to train on), got {params.select_conditions}"
        )
    cols = np.linspace(0, n - 1, params.select_conditions).round().astype(int)  # distinct: n > k
    return np.asarray(condition_index, dtype=np.int64)[cols]


def hold_out(
    dataset: Dataset, path_targets: dict | None, held: np.ndarray
) -> tuple[Dataset, dict | None]:
    """``dataset`` without the condition columns ``held`` (grid indices), and the path targets
    (the arrays :func:`prepare_data` reads) without those on them: what training may see."""
    keep = ~np.isin(dataset.condition_index, held)
    kept = dataclasses.replace(
        dataset,
        shelf_collision=dataset.shelf_collision[:, keep],
        clearance=dataset.clearance[:, keep],
        condition_index=dataset.condition_index[keep],
    )
    if path_targets is None:
        return kept, None
    rows = ~np.isin(np.asarray(path_targets["condition_index"]), held)
    keys = ("condition_index", "start", "goal", "targets")
    return kept, {k: np.asarray(path_targets[k])[rows] for k in keys}


@dataclass
class TrainingData:
    """The dataset as tensors, with per-condition index pools (padded, with counts)."""

    x: torch.Tensor  # (N, 6) scaled postures
    depth: torch.Tensor  # (C, 1, 60, 80) training condition images
    clearance: torch.Tensor  # (N, C) robot-shelf distance
    shelf: torch.Tensor  # (N, C) bool shelf collision
    free: tuple[torch.Tensor, torch.Tensor]  # (C, F) indices, (C,) counts
    colliding: tuple[torch.Tensor, torch.Tensor]
    near_region: tuple[torch.Tensor, torch.Tensor]  # free, flange within REGION_NEAR of a box
    endpoints: tuple[torch.Tensor, torch.Tensor]  # free, flange in a box, >= 5 cm clearance
    fingerprint: str
    condition_of: list[Condition] = field(default_factory=list)  # (C,) shelf of each column
    # extension (path distillation): target curves, scaled, and their per-column pools
    path_start: torch.Tensor | None = None  # (P, 6)
    path_goal: torch.Tensor | None = None  # (P, 6)
    path_target: torch.Tensor | None = None  # (P, points, 6)
    path_control: torch.Tensor | None = None  # (P, 6) the targets' quadratic Bezier controls
    paths: tuple[torch.Tensor, torch.Tensor] | None = None
    path_has: torch.Tensor | None = None  # (C,) bool: the column has targets
    path_clearance: torch.Tensor | None = None  # (P,) m, each target's least clearance (graze)


def _pools(mask: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """(N, C) bool -> padded (C, max count) index table and (C,) counts (min 1, pad index 0)."""
    counts = mask.sum(axis=0)
    table = np.zeros((mask.shape[1], max(1, int(counts.max()))), dtype=np.int64)
    for c in range(mask.shape[1]):
        idx = np.flatnonzero(mask[:, c])
        table[c, : len(idx)] = idx
    return torch.from_numpy(table), torch.from_numpy(np.maximum(counts, 1).astype(np.int64))


def _box_distance(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.maximum(np.maximum(lo - points, points - hi), 0.0), axis=-1)


def _target_clearance(scene: Scene, path_targets: dict, grid: dict) -> np.ndarray:
    """(P,) each target curve's least robot-shelf clearance (m) over its points, at its own
    training condition (MuJoCo, as the dataset's clearance)."""
    index = np.asarray(path_targets["condition_index"])
    targets = np.asarray(path_targets["targets"], dtype=float)
    out = np.empty(len(index))
    for ci in np.unique(index):
        scene.set_condition(grid[int(ci)].condition)
        for i in np.flatnonzero(index == ci):
            out[i] = float(scene.check(targets[i]).clearance.min())
    return out


def prepare_data(
    dataset: Dataset,
    depth_table: np.ndarray,
    path_targets: dict | None = None,
    target_clearance: bool = False,
) -> TrainingData:
    """Tensors and index pools from the dataset and the (495, 60, 80) depth table (and the
    ``data/path_targets.npz`` arrays for path distillation, if given; ``target_clearance``:
    also each target curve's least clearance to the shelf, for ``path_graze_weight``)."""
    grid = {g.index: g for g in conditions("train")}
    missing = [int(i) for i in dataset.condition_index if int(i) not in grid]
    if missing:
        raise InputError(f"dataset: condition indices {missing[:5]} are not training conditions")
    depth = torch.from_numpy(np.asarray(depth_table, np.float32)[dataset.condition_index])[:, None]
    free = ~dataset.collision  # (N, C)
    scene = Scene()
    flange = scene.flange_position(dataset.joints)  # (N, 3); FK does not depend on the shelf
    near = np.zeros_like(free)
    inside = np.zeros_like(free)
    for col, ci in enumerate(dataset.condition_index):
        cond = grid[int(ci)].condition
        q = flange - np.array([cond.x, cond.y, 0.0])
        dist = np.min([_box_distance(q, lo, hi) for lo, hi in region_boxes(cond).values()], 0)
        near[:, col] = dist <= REGION_NEAR
        inside[:, col] = dist == 0.0
    clear = (dataset.clearance >= ENDPOINT_CLEARANCE) & (
        dataset.env_clearance[:, None] >= ENDPOINT_CLEARANCE
    )
    h = hashlib.sha256()
    for arr in (dataset.joints_scaled, dataset.clearance, dataset.shelf_collision, depth.numpy()):
        h.update(np.ascontiguousarray(arr).tobytes())
    if path_targets is not None:
        for key in ("condition_index", "start", "goal", "targets"):
            h.update(np.ascontiguousarray(path_targets[key]).tobytes())
    paths = {}
    if path_targets is not None:
        column = {int(ci): col for col, ci in enumerate(dataset.condition_index)}
        cols = np.array([column.get(int(ci), -1) for ci in path_targets["condition_index"]])
        member = np.zeros((len(cols), len(column)), dtype=bool)
        member[np.flatnonzero(cols >= 0), cols[cols >= 0]] = True
        f32 = lambda a: torch.from_numpy(np.asarray(scale_joints(a), np.float32))  # noqa: E731
        paths = {
            "path_start": f32(path_targets["start"]),
            "path_goal": f32(path_targets["goal"]),
            "path_target": f32(path_targets["targets"]),
            "path_control": torch.from_numpy(
                bezier_controls(scale_joints(np.asarray(path_targets["targets"], float)))
            ),
            "paths": _pools(member),
            "path_has": torch.from_numpy(member.any(axis=0)),
        }
        if target_clearance:
            paths["path_clearance"] = torch.from_numpy(
                _target_clearance(scene, path_targets, grid).astype(np.float32)
            )
    return TrainingData(
        **paths,
        x=torch.from_numpy(np.asarray(dataset.joints_scaled, np.float32)),
        depth=depth,
        clearance=torch.from_numpy(np.asarray(dataset.clearance, np.float32)),
        shelf=torch.from_numpy(np.asarray(dataset.shelf_collision)),
        free=_pools(free),
        colliding=_pools(~free),
        near_region=_pools(free & near),
        endpoints=_pools(free & inside & clear),
        fingerprint=h.hexdigest()[:16],
        condition_of=[grid[int(ci)].condition for ci in dataset.condition_index],
    )


def bezier_controls(targets: np.ndarray, max_steps: int = 2000) -> np.ndarray:
    """(P, 6) float32 control points c of quadratic Bezier curves sampled as ``targets`` (P, n, 6):
    B(t) = (1 - t)^2 B(0) + 2 t (1 - t) c + t^2 B(1), c by least squares over the interior points.

    The ``path_targets`` stage samples a curve of S steps at the rounded indices
    ``round(linspace(0, S - 1, n))``, so t_j is that index / (S - 1), not exactly j / (n - 1);
    S is found as the one (n <= S <= max_steps) whose t fit the curves best (exact: residual at
    float rounding), j / (n - 1) being S = n."""
    targets = np.asarray(targets, dtype=float)
    n = targets.shape[1]
    if n < 3:
        raise InputError(f"path targets with {n} points: stratified sampling needs >= 3")

    def fit(curves, t):
        s, g, t = curves[:, :1], curves[:, -1:], t[1:-1, None]
        b = 2 * t * (1 - t)
        c = ((curves[:, 1:-1] - (1 - t) ** 2 * s - t**2 * g) * b).sum(axis=1) / (b**2).sum()
        rec = (1 - t) ** 2 * s + b * c[:, None] + t**2 * g
        return c, float(((rec - curves[:, 1:-1]) ** 2).sum())

    def params_of(steps):
        return np.linspace(0, steps - 1, n).round() / (steps - 1)

    sample = targets[:: max(1, len(targets) // 64)]
    residual = [fit(sample, params_of(steps))[1] for steps in range(n, max_steps + 1)]
    c, _ = fit(targets, params_of(n + int(np.argmin(residual))))
    return c.astype(np.float32)


def stratified_targets(
    start: torch.Tensor, control: torch.Tensor, goal: torch.Tensor, points: int, gen
) -> tuple[torch.Tensor, torch.Tensor]:
    """Line parameters (M, points) — 0, one uniform draw in each of points - 2 equal strata of
    (0, 1), 1 — and the quadratic Bezier targets (M, points, 6) there (``train.path_sampling``)."""
    m = len(start)
    inner = (torch.arange(points - 2) + torch.rand(m, points - 2, generator=gen)) / (points - 2)
    t = torch.cat([torch.zeros(m, 1), inner, torch.ones(m, 1)], dim=1)
    u = t[:, :, None]
    target = (
        (1 - u) ** 2 * start[:, None] + 2 * u * (1 - u) * control[:, None] + u**2 * goal[:, None]
    )
    return t, target


def smooth_triplets(m: int, random: int, waypoints: int, gen) -> torch.Tensor:
    """(m, 3 (2 + random)) line parameters t - h, t, t + h of L_smooth's triplets, h = 1 /
    (waypoints - 1): centres h and 1 - h (the lines' ends), then ``random`` uniform in
    [h, 1 - h]."""
    h = 1.0 / (waypoints - 1)
    centres = torch.cat(
        [
            torch.tensor([h, 1.0 - h]).expand(m, 2),
            h + (1.0 - 2 * h) * torch.rand(m, random, generator=gen),
        ],
        dim=1,
    )
    return (centres[:, :, None] + torch.tensor([-h, 0.0, h])).reshape(m, 3 * centres.shape[1])


def _smooth_codes(batch, z_s, z_g, pidx) -> tuple[torch.Tensor, torch.Tensor]:
    """The latent codes (M * 3 S, 6) of L_smooth's triplets on the lines z_s -> z_g, and their
    condition index."""
    t = batch.smooth_t.to(z_s.device)[:, :, None]
    codes = (z_s[:, None] + t * (z_g - z_s)[:, None]).reshape(-1, 6)
    return codes, pidx.repeat_interleave(t.shape[1])


def _line_t(batch, points: int, device) -> torch.Tensor:
    """(M or 1, points, 1) the parameters at which G's latent lines meet their targets."""
    if batch.path_t is not None:
        return batch.path_t.to(device)[:, :, None]
    return torch.linspace(0.0, 1.0, points, device=device)[None, :, None]


def _draw(pool: tuple[torch.Tensor, torch.Tensor], cond: torch.Tensor, gen) -> torch.Tensor:
    table, counts = pool
    pick = (torch.rand(len(cond), generator=gen) * counts[cond]).long()
    return table[cond, pick]


@dataclass
class Batch:
    depth: torch.Tensor  # (K, 1, 60, 80)
    cond: torch.Tensor  # (K,) column of the training condition
    index: torch.Tensor  # (B,) into K, for free/colliding/z alike
    x_free: torch.Tensor  # (B, 6)
    clearance_free: torch.Tensor  # (B,)
    x_col: torch.Tensor  # (B, 6)
    shelf_col: torch.Tensor  # (B,) bool
    z: torch.Tensor  # (B, 6) uniform codes (the first n_line replaced by line points later)
    line_a: torch.Tensor  # (L, 6) scaled endpoint postures of the line points
    line_b: torch.Tensor
    line_t: torch.Tensor  # (L, 1)
    # extension (path distillation), None when off
    path_start: torch.Tensor | None = None  # (M, 6) scaled
    path_goal: torch.Tensor | None = None  # (M, 6)
    path_target: torch.Tensor | None = None  # (M, points, 6)
    path_index: torch.Tensor | None = None  # (M,) into K
    path_t: torch.Tensor | None = None  # (M, points) line parameters (stratified), else None
    path_weight: torch.Tensor | None = None  # (M,) per-curve weights (path_graze_weight)
    smooth_t: torch.Tensor | None = None  # (M, 3 S) triplets t - h, t, t + h of L_smooth


def sample_batch(
    data: TrainingData, params: TrainParams, gen: torch.Generator, device: str = "cpu"
) -> Batch:
    """One batch (see :class:`Batch`), drawn on the CPU with ``gen`` only (reproducible,
    resumable), then moved to ``device``."""
    n_cond = data.depth.shape[0]
    k = min(params.conditions_per_batch, n_cond)
    b = params.batch_size
    cond = torch.randperm(n_cond, generator=gen)[:k]
    index = torch.arange(b) % k
    c_of = cond[index]
    i_free = _draw(data.free, c_of, gen)
    n_region = round(b * params.region_fraction)
    if n_region:
        i_free[:n_region] = _draw(data.near_region, c_of[:n_region], gen)
    i_col = _draw(data.colliding, c_of, gen)
    z = torch.rand(b, 6, generator=gen)
    n_line = round(b * params.line_fraction)
    a = _draw(data.endpoints, c_of[:n_line], gen)
    bb = _draw(data.endpoints, c_of[:n_line], gen)
    t = torch.rand(n_line, 1, generator=gen)
    shelf_col = data.shelf[i_col, c_of]
    batch = Batch(
        depth=data.depth[cond],
        cond=cond,
        index=index,
        x_free=data.x[i_free],
        clearance_free=data.clearance[i_free, c_of],
        x_col=data.x[i_col],
        shelf_col=shelf_col,
        z=z,
        line_a=data.x[a],
        line_b=data.x[bb],
        line_t=t,
    )
    if params.lambda_path > 0 and data.paths is not None:
        m = min(params.path_batch, b)
        c_path = c_of[:m]
        keep = data.path_has[c_path]  # conditions without a target curve are left out
        pick = _draw(data.paths, c_path, gen)[keep]
        batch.path_start = data.path_start[pick]
        batch.path_goal = data.path_goal[pick]
        batch.path_target = data.path_target[pick]
        batch.path_index = index[:m][keep]
        if params.path_graze_weight != 0 and data.path_clearance is not None:
            near = (1.0 - data.path_clearance[pick] / params.path_graze_m).clamp(0.0, 1.0)
            batch.path_weight = 1.0 + params.path_graze_weight * near
        if params.lambda_smooth > 0:
            batch.smooth_t = smooth_triplets(
                len(batch.path_index), params.smooth_triplets, params.smooth_waypoints, gen
            )
        if params.path_sampling == "stratified":
            batch.path_t, batch.path_target = stratified_targets(
                batch.path_start,
                data.path_control[pick],
                batch.path_goal,
                data.path_target.shape[1],
                gen,
            )
    if str(device) == "cpu":
        return batch
    moved = {}
    for f in dataclasses.fields(batch):
        value = getattr(batch, f.name)
        moved[f.name] = None if value is None else value.to(device)
    return Batch(**moved)


# --------------------------------------------------------------------------------------- state
class _HardBatch(NamedTuple):
    """One step's draw from the hard-negative buffer, on the training device."""

    idx: torch.Tensor  # condition index of each mined code
    z: torch.Tensor  # the mined latent codes
    x: torch.Tensor  # the colliding postures G gave them at mining (scaled joints)
    weight_d: torch.Tensor  # D's weight on each (switch weight x valid x lambda_hardneg_d)
    valid: torch.Tensor  # 1 where the buffer slot holds a mined code
    deficit: torch.Tensor  # sum over contacts under the margin of (margin - distance), m
    grad: torch.Tensor  # gradient of the deficit in the scaled joints


@dataclass
class TrainState:
    """Everything a resumed run needs: networks, optimisers, batch RNG, step."""

    generator: torch.nn.Module
    encoder: torch.nn.Module
    discriminator: torch.nn.Module
    classifier: torch.nn.Module | None
    opt_ge: torch.optim.Optimizer
    opt_d: torch.optim.Optimizer
    opt_c: torch.optim.Optimizer | None
    rng: torch.Generator
    step: int = 0
    hard: hard_negatives.HardNegatives | None = None  # extension: the replay buffer
    # extension (train.ema_decay): {"generator": ..., "encoder": ...} weight averages
    ema: dict[str, torch.optim.swa_utils.AveragedModel] | None = None

    def modules(self) -> dict[str, torch.nn.Module]:
        mods = {
            "generator": self.generator,
            "encoder": self.encoder,
            "discriminator": self.discriminator,
        }
        if self.classifier is not None:
            mods["classifier"] = self.classifier
        return mods

    def optimisers(self) -> dict[str, torch.optim.Optimizer]:
        opts = {"opt_ge": self.opt_ge, "opt_d": self.opt_d}
        if self.opt_c is not None:
            opts["opt_c"] = self.opt_c
        return opts

    def state_dict(self) -> dict:
        state = {
            "step": self.step,
            "rng": self.rng.get_state(),
            **{k: m.state_dict() for k, m in self.modules().items()},
            **{k: o.state_dict() for k, o in self.optimisers().items()},
        }
        if self.hard is not None:
            state["hard_negatives"] = self.hard.state_dict()
        if self.ema is not None:
            state["ema"] = {k: a.state_dict() for k, a in self.ema.items()}
        return state

    def load_state_dict(self, state: dict) -> None:
        self.step = int(state["step"])
        self.rng.set_state(state["rng"])
        for k, m in self.modules().items():
            m.load_state_dict(state[k])
        for k, o in self.optimisers().items():
            o.load_state_dict(state[k])
        if self.hard is not None:
            self.hard.load_state_dict(state["hard_negatives"])
        if self.ema is not None:
            for k, a in self.ema.items():
                a.load_state_dict(state["ema"][k])

    def update_ema(self) -> None:
        """One EMA step of G's and E's weights (after their optimiser's step)."""
        for k, average in (self.ema or {}).items():
            average.update_parameters(self.modules()[k])

    def load_ema(self) -> None:
        """G's and E's weights := their averages (buffers stay the live ones)."""
        for k, average in (self.ema or {}).items():
            net = self.modules()[k]
            names = dict(net.named_parameters()).keys()
            averaged = average.module.state_dict()
            net.load_state_dict({**net.state_dict(), **{n: averaged[n] for n in names}})


def init_state(
    model_params: ModelParams, params: TrainParams, depth: torch.Tensor | None = None
) -> TrainState:
    """Fresh networks and optimisers from ``params.seed`` (``depth``: the training images, for
    ``model.standardize_depth``)."""
    g, e, d = build_networks(model_params, params.seed)
    classifier = None
    if params.lambda_line > 0:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(params.seed + 1)
            classifier = Discriminator(model_params)
    if model_params.standardize_depth and depth is not None:
        for net in (g, e, d, classifier):
            if net is not None:
                net.features.set_depth_statistics(depth)
    betas = tuple(params.betas)
    opt_ge = torch.optim.Adam([*g.parameters(), *e.parameters()], lr=params.lr, betas=betas)
    opt_d = torch.optim.Adam(d.parameters(), lr=params.lr, betas=betas)
    opt_c = None
    if classifier is not None:
        opt_c = torch.optim.Adam(classifier.parameters(), lr=params.lr, betas=(0.9, 0.999))
    rng = torch.Generator().manual_seed(params.seed)
    hard = None
    if params.hardneg_every > 0:
        if depth is None:
            raise ValueError("hard negatives need the training images (depth) to size the buffer")
        hard = hard_negatives.HardNegatives.empty(
            depth.shape[0], params.hardneg_buffer, params.seed
        )
    ema = None
    if params.ema_decay > 0:
        from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

        average = get_ema_multi_avg_fn(params.ema_decay)
        # a flow's E (G^-1) has no weights of its own: it reads the averaged G
        nets = [(k, n) for k, n in (("generator", g), ("encoder", e)) if list(n.parameters())]
        ema = {k: AveragedModel(net, multi_avg_fn=average) for k, net in nets}
    return TrainState(g, e, d, classifier, opt_ge, opt_d, opt_c, rng, hard=hard, ema=ema)


def learning_rate(params: TrainParams, step: int) -> float:
    """lr at ``step`` (a pure function of the step, so nothing to restore on resume)."""
    if params.lr_schedule == "constant":
        return params.lr
    frac = min(1.0, step / max(1, params.steps))
    lo = params.lr * params.lr_final_fraction
    return lo + 0.5 * (params.lr - lo) * (1.0 + math.cos(math.pi * frac))


def lambda_map_at(params: TrainParams, step: int) -> float:
    """lambda_map at ``step``: constant, or cosine from lambda_map to lambda_map_final."""
    if params.lambda_map_final is None:
        return params.lambda_map
    frac = min(1.0, step / max(1, params.steps))
    lo, hi = params.lambda_map_final, params.lambda_map
    return lo + 0.5 * (hi - lo) * (1.0 + math.cos(math.pi * frac))


def line_ramp(params: TrainParams, step: int) -> float:
    """Curriculum factor of lambda_line: 0 before ``line_start_step``, then a linear ramp."""
    if step < params.line_start_step:
        return 0.0
    if params.line_ramp_steps <= 0:
        return 1.0
    return min(1.0, (step - params.line_start_step + 1) / params.line_ramp_steps)


def warmup(params: TrainParams, step: int) -> float:
    """Ramp factor of lambda_GAN and lambda_col (1 without a warm-up)."""
    if params.col_warmup_steps <= 0:
        return 1.0
    return min(1.0, step / params.col_warmup_steps)


def _together(net: nn.Module) -> bool:
    """Whether ``net.forward_features`` treats the samples of a call independently (a flow's
    ``independent_samples``), so that one call on the concatenated inputs equals separate calls;
    batch norm in the trunks makes each call's statistics its own, so their calls stay apart."""
    return getattr(net, "independent_samples", False)


def _evaluate(net: nn.Module, calls, gates) -> list[torch.Tensor]:
    """``net.forward_features(x, gates, index)`` for each ``(x, index)`` of ``calls``, as one
    call on their concatenation (for a net that passes ``_together``; ~1.4x faster for a flow,
    whose per-call overhead dominates)."""
    xs, idxs = zip(*calls, strict=True)
    return list(
        net.forward_features(torch.cat(xs), gates, torch.cat(idxs)).split([len(x) for x in xs])
    )


def train_step(
    state: TrainState,
    batch: Batch,
    params: TrainParams,
    data: TrainingData | None = None,
    mining_scene: Scene | None = None,
) -> dict[str, float]:
    """One D update, one G/E update (and a classifier update); returns the metrics. ``data``
    and ``mining_scene`` are needed only by the hard-negative extension."""
    g, e, d, clf = state.generator, state.encoder, state.discriminator, state.classifier
    idx = batch.index
    ramp = warmup(params, state.step)
    lr = learning_rate(params, state.step)
    for opt in state.optimisers().values():
        for group in opt.param_groups:
            group["lr"] = lr
    metrics: dict[str, float] = {"train/lr": lr}

    # codes: uniform, the first L on latent lines between encoded endpoint postures
    z = batch.z
    n_line = len(batch.line_t)
    gates_e = e.condition_features(batch.depth)
    if n_line:
        li = idx[:n_line]
        with torch.no_grad():
            za = e.forward_features(batch.line_a, gates_e, li).clamp(0, 1)
            zb = e.forward_features(batch.line_b, gates_e, li).clamp(0, 1)
        z = z.clone()
        z[:n_line] = za + batch.line_t * (zb - za)

    # ---- D step: -(lambda_GAN L_GAN + lambda_col L_col)
    near_ok, col_weight = losses.switch_weights(
        batch.clearance_free,
        batch.shelf_col,
        clearance_switch=params.clearance_switch,
        lambda_col=params.lambda_col * ramp,
        lambda_col_shelf=params.lambda_col_shelf * ramp,
    )
    hard = None
    if state.hard is not None:
        n_hard = max(1, round(params.batch_size * params.hardneg_fraction))
        idx_h = idx[:n_hard]
        z_h, x_h, shelf_h, valid_h, deficit_h, grad_h = (
            t.to(idx.device) for t in state.hard.draw(batch.cond.cpu()[idx_h.cpu()])
        )
        _, w_h = losses.switch_weights(
            torch.zeros(len(x_h), device=idx.device),
            shelf_h,
            clearance_switch=params.clearance_switch,
            lambda_col=params.lambda_col * ramp,
            lambda_col_shelf=params.lambda_col_shelf * ramp,
        )
        hard = _HardBatch(
            idx=idx_h,
            z=z_h,
            x=x_h,
            weight_d=w_h * valid_h * params.lambda_hardneg_d,
            valid=valid_h,
            deficit=deficit_h,
            grad=grad_h,
        )
    for _ in range(params.d_steps):
        with torch.no_grad():
            fake = g(z, batch.depth, idx)
        gates_d = d.condition_features(batch.depth)
        use_col = params.lambda_col > 0 or params.lambda_col_shelf > 0
        loss_d, m = losses.discriminator_loss(
            d.forward_features(batch.x_free, gates_d, idx)[:, 0],
            d.forward_features(fake, gates_d, idx)[:, 0],
            d.forward_features(batch.x_col, gates_d, idx)[:, 0] if use_col else None,
            col_weight if use_col else None,
            lambda_gan=params.lambda_gan * max(ramp, 1e-3),
        )
        if hard is not None:
            l_hd, m_hd = losses.hard_negative_d_loss(
                d.forward_features(hard.x, gates_d, hard.idx)[:, 0], hard.weight_d
            )
            loss_d = loss_d + l_hd
            metrics.update(m_hd)
        state.opt_d.zero_grad(set_to_none=True)
        loss_d.backward()
        state.opt_d.step()
        metrics.update(m)

    # ---- G/E step
    gates_g = g.condition_features(batch.depth)
    with torch.no_grad():
        gates_d = d.condition_features(batch.depth)
    lam_map = lambda_map_at(params, state.step)
    use_path = params.lambda_path > 0 and batch.path_target is not None and len(batch.path_index)
    pre = {}  # a flow's G outputs of this step from one call (the trunks: one call each, below)
    if params.lambda_rec == 0 and _together(g) and _together(e):
        calls = {"fake": (z, idx)}
        if lam_map > 0:
            calls["map"] = (batch.x_free, idx)
        if use_path:
            points, pidx = batch.path_target.shape[1], batch.path_index
            z_s, z_g = _evaluate(e, [(batch.path_start, pidx), (batch.path_goal, pidx)], gates_e)
            t = _line_t(batch, points, z_s.device)
            z_line = (z_s[:, None] + t * (z_g - z_s)[:, None]).reshape(-1, 6)
            calls["line"] = (z_line, pidx.repeat_interleave(points))
            if batch.smooth_t is not None:
                calls["smooth"] = _smooth_codes(batch, z_s, z_g, pidx)
        pre = dict(zip(calls, _evaluate(g, list(calls.values()), gates_g), strict=True))
    fake = pre["fake"] if pre else g.forward_features(z, gates_g, idx)  # (B, 6)
    l_gan, m = losses.generator_gan_loss(
        d.forward_features(fake, gates_d, idx)[:, 0], params.gan_loss
    )
    metrics.update(m)
    total = params.lambda_gan * ramp * l_gan
    z_free = None
    if params.lambda_rec > 0:
        z_free = e.forward_features(batch.x_free, gates_e, idx)
        x_rec = g.forward_features(z_free, gates_g, idx)
        z_rec = e.forward_features(fake, gates_e, idx)
        l_rec, m = losses.reconstruction_loss(
            batch.x_free, x_rec, z, z_rec, near_ok if params.switch_rec else None
        )
        metrics.update(m)
        total = total + params.lambda_rec * l_rec
    # (else a flow's E = G^-1: nothing to reconstruct)
    if lam_map > 0:
        x_map = pre["map"] if pre else g.forward_features(batch.x_free, gates_g, idx)
        l_map, m = losses.map_loss(batch.x_free, x_map, near_ok)
        metrics.update(m)
        total = total + lam_map * l_map
    if use_path:
        m, points = batch.path_target.shape[:2]
        if pre:
            theta_line = pre["line"]
        else:
            pidx = batch.path_index
            z_s = e.forward_features(batch.path_start, gates_e, pidx)
            z_g = e.forward_features(batch.path_goal, gates_e, pidx)
            t = _line_t(batch, points, z_s.device)
            z_line = (z_s[:, None] + t * (z_g - z_s)[:, None]).reshape(-1, 6)
            theta_line = g.forward_features(z_line, gates_g, pidx.repeat_interleave(points))
        w = torch.ones(points, device=z_s.device)
        w[0] = w[-1] = params.path_end_weight
        l_path, m_path = losses.path_loss(
            theta_line.reshape(m, points, 6), batch.path_target, w, batch.path_weight
        )
        metrics.update(m_path)
        total = total + params.lambda_path * l_path
        if batch.smooth_t is not None:
            if pre:
                theta_smooth = pre["smooth"]
            else:
                codes, cidx = _smooth_codes(batch, z_s, z_g, pidx)
                theta_smooth = g.forward_features(codes, gates_g, cidx)
            l_smooth, m_smooth = losses.smoothness_loss(
                theta_smooth.reshape(m, -1, 3, 6), params.smooth_waypoints
            )
            metrics.update(m_smooth)
            total = total + params.lambda_smooth * l_smooth
    if hard is not None:
        fake_h = g.forward_features(hard.z, gates_g, hard.idx)
        l_hg, m = losses.hard_negative_g_loss(
            d.forward_features(fake_h, gates_d, hard.idx)[:, 0], hard.valid
        )
        metrics.update(m)
        total = total + params.lambda_hardneg_g * l_hg
        if params.lambda_hardneg_push > 0:
            l_hp, m = losses.hard_negative_push_loss(
                fake_h, hard.x, hard.deficit, hard.grad, hard.valid
            )
            metrics.update(m)
            total = total + params.lambda_hardneg_push * l_hp
    lam_line = params.lambda_line * line_ramp(params, state.step)
    if clf is not None and n_line and lam_line > 0:
        with torch.no_grad():
            gates_c = clf.condition_features(batch.depth)
        fake_line = fake[:n_line]
        if params.line_encoder_grad:  # the line's ends carry E's gradient
            li = idx[:n_line]
            za = e.forward_features(batch.line_a, gates_e, li).clamp(0, 1)
            zb = e.forward_features(batch.line_b, gates_e, li).clamp(0, 1)
            fake_line = g.forward_features(za + batch.line_t * (zb - za), gates_g, li)
        l_line, m = losses.line_collision_loss(
            clf.forward_features(fake_line, gates_c, idx[:n_line])[:, 0]
        )
        metrics.update(m)
        total = total + lam_line * l_line
        metrics["train/lambda_line"] = lam_line
    state.opt_ge.zero_grad(set_to_none=True)
    total.backward()
    state.opt_ge.step()
    state.update_ema()
    metrics["loss/ge_total"] = float(total.detach())
    metrics["train/lambda_map"] = lam_map
    if z_free is not None:
        metrics["train/encoder_code_min_face_distance"] = float(
            torch.minimum(z_free, 1 - z_free).detach().min(dim=1).values.median()
        )
    if state.hard is not None and state.step % params.hardneg_every == 0:
        if data is None or mining_scene is None:
            raise ValueError("hard negatives need train_step(..., data=, mining_scene=)")
        metrics.update(
            hard_negatives.mine(
                state.hard,
                g,
                e,
                [t.detach() for t in gates_g],
                [t.detach() for t in gates_e],
                batch.cond.cpu(),
                data.endpoints,
                data.x,
                data.condition_of,
                mining_scene,
                params.hardneg_pairs,
                params.hardneg_points,
                params.hardneg_push_m if params.lambda_hardneg_push > 0 else 0.0,
            )
        )

    # ---- extension: the collision classifier on the labels
    if clf is not None:
        x = torch.cat([batch.x_free, batch.x_col])
        y = torch.cat(
            [
                torch.zeros(len(batch.x_free), dtype=torch.bool, device=x.device),
                torch.ones(len(batch.x_col), dtype=torch.bool, device=x.device),
            ]
        )
        logit = clf(x, batch.depth, torch.cat([idx, idx]))[:, 0]
        l_c, m = losses.classifier_loss(logit, y)
        state.opt_c.zero_grad(set_to_none=True)
        l_c.backward()
        state.opt_c.step()
        metrics.update(m)
    state.step += 1
    return metrics


# --------------------------------------------------------------------------------------- loop
def _fingerprint(model_params: ModelParams, params: TrainParams, variant: str, data_fp: str) -> str:
    text = json.dumps(
        [to_dict(model_params), recorded_params(params), variant, data_fp], sort_keys=True
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _save_torch(path: Path, payload: dict) -> None:
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def _truncate_dvclive(log_dir: Path, step: int) -> None:
    """Drop DVCLive rows logged after ``step`` (the run died after its last checkpoint)."""
    for tsv in (log_dir / "plots" / "metrics").rglob("*.tsv"):
        lines = tsv.read_text().splitlines()
        if not lines:
            continue
        head, rows = lines[0], lines[1:]
        col = head.split("\t").index("step")
        keep = [r for r in rows if int(r.split("\t")[col]) <= step]
        tsv.write_text("\n".join([head, *keep]) + "\n")


def as_latent_model(
    state: TrainState, model_params: ModelParams, params: TrainParams, variant: str
) -> LatentModel:
    """The current networks as a :class:`LatentModel` (switches them to eval mode)."""
    return LatentModel(
        state.generator,
        state.encoder,
        state.discriminator,
        model_params,
        train_params={**recorded_params(params), "variant": variant},
        step=state.step,
        variant=variant,
    )


def _snapshot(state: TrainState, score: float) -> dict:
    """The networks (copies of their state dicts), step, batch RNG and selection score now."""
    return {
        "step": state.step,
        "score": score,
        "rng": state.rng.get_state(),
        "modules": {k: copy.deepcopy(m.state_dict()) for k, m in state.modules().items()},
    }


def _read_resume(checkpoint: Path, fp: str) -> dict | None:
    """The saved checkpoint (``state``, and ``best``: the selection's snapshot so far, when
    selecting) when ``checkpoint`` is from these params and data; a checkpoint from other params
    or data is deleted (start afresh)."""
    if not checkpoint.is_file():
        return None
    saved = torch.load(checkpoint, map_location="cpu", weights_only=False)
    if saved.get("fingerprint") == fp:
        return saved
    checkpoint.unlink()
    return None


def _checkpoint_payload(fp: str, state: TrainState, best: dict | None) -> dict:
    payload = {"fingerprint": fp, "state": state.state_dict()}
    if best is not None:
        payload["best"] = best
    return payload


def train(
    model_params: ModelParams,
    params: TrainParams,
    variant: str,
    dataset: Dataset,
    depth_table: np.ndarray,
    out_model: str | Path,
    log_dir: str | Path | None,
    checkpoint: str | Path,
    *,
    stop_after: int | None = None,
    path_targets: dict | None = None,
    extensions: dict[str, dict] | None = None,
    candidate_score: Callable | None = None,
) -> dict:
    """Train one variant; write the model, DVCLive logs and resume checkpoints; return metrics.

    ``stop_after`` ends the run after that many steps *of this call* as if it were killed right
    after a checkpoint (tests of resume). ``path_targets``: the ``data/path_targets.npz`` arrays,
    used when ``lambda_path`` > 0. ``extensions``: params.yaml's ``variants`` section.
    With ``select_every`` > 0 the selection's conditions are held out of both, model.pt is the
    best snapshot, and the metrics add ``selected_step`` and ``select`` (its score; a resumed
    run continues from the checkpoint's best snapshot). ``candidate_score``: the score of
    ``select_metric: candidates``, ``(model, quality set, scene, K) -> share``
    (``motion.selection.candidate_success``; the learning layer does not import the planner).
    """
    torch.set_num_threads(params.threads)
    params = variant_params(params, variant, extensions)
    model_params = variant_model_params(model_params, variant, extensions)
    device = resolve_device(params.device, "train.device")
    ctx = distributed.init(device)  # torchrun: this rank's device; else the identity
    device = ctx.device
    distributed.check_params(params, ctx)
    params.validate()
    if params.lambda_path > 0 and path_targets is None:
        raise InputError("params key train.lambda_path > 0 needs data/path_targets.npz")
    if params.select_every and params.select_metric == "candidates" and candidate_score is None:
        raise InputError(
            "params key train.select_metric=candidates needs the planner's candidate pass: "
            "train(candidate_score=motion.selection.candidate_success), as pipeline/train.py passes"
        )
    held = selection_conditions(dataset.condition_index, params)  # grid indices; () when off
    if len(held):
        dataset, path_targets = hold_out(dataset, path_targets, held)
    data = prepare_data(
        dataset,
        depth_table,
        path_targets if params.lambda_path > 0 else None,
        target_clearance=params.lambda_path > 0 and params.path_graze_weight != 0,
    )
    # the device is not part of the fingerprint: a run may resume on another device
    fp = _fingerprint(
        model_params, dataclasses.replace(params, device="cpu"), variant, data.fingerprint
    )
    state = init_state(model_params, params, data.depth)
    for mod in [*state.modules().values(), *(state.ema or {}).values()]:
        mod.to(device)  # in place: the optimisers keep their parameters
    checkpoint = Path(checkpoint)
    resumed_from = 0
    best = None  # the selection's snapshot so far (see _snapshot)
    saved = ctx.broadcast(_read_resume(checkpoint, fp) if ctx.is_main else None)  # rank 0's
    if saved is not None:
        state.load_state_dict(saved["state"])  # Adam moves its state to the params' device
        best = saved.get("best")
        resumed_from = state.step
    distributed.prepare(state.modules(), state.optimisers().values(), ctx)
    live = None
    if log_dir is not None and ctx.is_main:
        from dvclive import Live

        log_dir = Path(log_dir)
        if resumed_from:
            _truncate_dvclive(log_dir, resumed_from)
        try:
            live = Live(str(log_dir), resume=bool(resumed_from), dvcyaml=None, save_dvc_exp=False)
        except Exception as exc:  # dvclive 3.49 fails in a git repo without commits (SCMError)
            print(f"warning: no DVCLive curves ({type(exc).__name__}: {exc}); commit to git first")
            live = None
    if live is not None:
        if not resumed_from:
            live.log_params(
                {"variant": variant, **recorded_params(params), "model": to_dict(model_params)}
            )

    test = conditions("test")
    val_items = [
        test[i] for i in np.linspace(0, len(test) - 1, params.validation_conditions).astype(int)
    ]
    scene = Scene(val_items[0].condition)
    val_set = build_quality_set(
        val_items,
        depth_table[[g.index for g in val_items]],
        params.validation_samples,
        1,
        seed=1,
        scene=scene,
    )
    select_set = None
    if len(held) and ctx.is_main:
        train_grid = {g.index: g for g in conditions("train")}
        # each condition select_queries times in a row: quality.py's query i takes region pair
        # i mod 6, so one condition's queries have distinct pairs
        items = [train_grid[int(i)] for i in held for _ in range(params.select_queries)]
        select_set = build_quality_set(
            items,
            depth_table[[g.index for g in items]],
            SELECT_SAMPLES,
            1,
            seed=SELECT_SEED,
            scene=scene,
        )
    start = time.perf_counter()
    bar = tqdm(
        total=params.steps,
        initial=state.step,
        desc=f"train {variant}",
        unit="step",
        smoothing=0.05,
        disable=not ctx.is_main,
    )
    acc: dict[str, list[float]] = {}
    last_val: dict[str, float] = {}
    stop_at = None if stop_after is None else state.step + stop_after
    log_every = max(1, min(50, params.validate_every))
    for mod in state.modules().values():
        mod.train()
    mining_scene = Scene() if state.hard is not None else None
    while state.step < params.steps:
        batch = distributed.shard_batch(sample_batch(data, params, state.rng, device), ctx)
        m = train_step(state, batch, params, data, mining_scene)
        for k, v in m.items():
            acc.setdefault(k, []).append(v)
        step = state.step
        if step % log_every == 0 or step == params.steps:
            means = ctx.mean({k: float(np.mean(v)) for k, v in acc.items()})
            acc.clear()
            bar.set_postfix(
                {
                    k.split("/")[-1]: f"{means[k]:.3g}"
                    for k in ("loss/d_total", "loss/gan_g", "loss/rec", "loss/map")
                    if k in means
                }
            )
            if live is not None:
                live.step = step
                for k, v in means.items():
                    live.log_metric(k, v)
        if (step % params.validate_every == 0 or step == params.steps) and ctx.is_main:
            last_val = evaluate_quality(
                as_latent_model(state, model_params, params, variant), val_set, scene
            )
            for mod in state.modules().values():
                mod.train()
            if live is not None:
                live.step = step
                for k, v in last_val.items():
                    if k != "conditions":
                        live.log_metric(f"eval/{k}", v)
                live.make_summary()
        if select_set is not None and (step % params.select_every == 0 or step == params.steps):
            dense = params.select_metric == "dense"
            latent_model = as_latent_model(state, model_params, params, variant)
            quality = evaluate_quality(
                latent_model, select_set, scene, dense_step=SELECT_DENSE_STEP if dense else None
            )
            score = quality["c/dense_success" if dense else "c/success"]
            if params.select_metric == "candidates":
                score = quality["c/candidate_success"] = candidate_score(
                    latent_model, select_set, scene, SELECT_CANDIDATES
                )
            for mod in state.modules().values():
                mod.train()
            if best is None or score > best["score"]:  # ties: the earlier step
                best = _snapshot(state, score)
            if live is not None:
                live.step = step
                live.log_metric("select/line_success", quality["c/success"])
                live.log_metric("select/line_collision_free", quality["c/collision_free"])
                if params.select_metric != "line":
                    live.log_metric(f"select/{params.select_metric}_success", score)
                live.log_metric("select/best_step", best["step"])
        if step % params.checkpoint_every == 0 and step < params.steps and ctx.is_main:
            _save_torch(checkpoint, _checkpoint_payload(fp, state, best))
        bar.update(1)
        if stop_at is not None and step >= stop_at and step < params.steps:
            if ctx.is_main:
                _save_torch(checkpoint, _checkpoint_payload(fp, state, best))
            bar.close()
            return {"interrupted_at": step}
    bar.close()
    if not ctx.is_main:
        return {"variant": variant, "steps": params.steps, "rank": ctx.rank}
    elapsed = time.perf_counter() - start
    rng = state.rng.get_state()
    if best is not None:  # model.pt is the best snapshot ("validation" stays the last step's)
        for k, mod in state.modules().items():
            mod.load_state_dict(best["modules"][k])
        state.step, rng = best["step"], best["rng"]
    state.load_ema()  # train.ema_decay: model.pt is G's and E's average (likewise)
    model = as_latent_model(state, model_params, params, variant)
    save_model(out_model, model, extra={"rng": rng, "fingerprint": fp})
    metrics = {
        "variant": variant,
        "steps": params.steps,
        "resumed_from": resumed_from,
        "seconds": elapsed,
        "steps_per_second": (params.steps - resumed_from) / elapsed if elapsed > 0 else None,
        "validation": last_val,
    }
    if best is not None:
        metrics["selected_step"] = best["step"]
        metrics["select"] = {
            "metric": params.select_metric,
            f"{params.select_metric}_success": best["score"],
            "conditions": len(held),
            "queries": len(held) * params.select_queries,
            "condition_indices": [int(i) for i in held],
        }
    n_q = min(params.quality_conditions, len(test))
    if n_q:
        items = test[:n_q]
        qset = build_quality_set(
            items, depth_table[[g.index for g in items]], 256, 2, seed=2, scene=scene
        )
        metrics["quality_test"] = evaluate_quality(model, qset, scene)
    if live is not None:
        live.end()
    checkpoint.unlink(missing_ok=True)
    return metrics
