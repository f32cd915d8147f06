"""Typed parameters: ``params.yaml`` is the one source; each section is a frozen dataclass.

Every stage loads only the sections it reads (the keys ``dvc.yaml`` lists for it). Unknown keys,
missing sections and wrong types fail before any heavy work with a message naming the key.
Profiles (``profiles/<name>.yaml``) are partial overlays merged into ``params.yaml`` by
``python -m latentcgan.config apply profiles/<name>.yaml`` (``make repro PROFILE=...`` merges it
into its own workspace's copy instead: ``experiments/profile_workspace.py``).
"""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from dataclasses import dataclass, fields
from pathlib import Path

import yaml

from latentcgan.errors import InputError

PARAMS_FILE = "params.yaml"


@dataclass(frozen=True)
class SceneParams:
    """How the condition images are made."""

    depth_supersample: int = 3
    """Rays per pixel side for the 60 x 80 depth image (s x s rays averaged per pixel)."""


@dataclass(frozen=True)
class CollectParams:
    """The ``collect`` stage: random postures labelled for every training condition."""

    n_postures: int = 50_000
    """Uniform random postures in the joint ranges (paper: 50,000 data points)."""
    seed: int = 0
    """Seed of the posture sampler."""
    workers: int = 2
    """Worker processes (MuJoCo checks don't speed up with threads)."""
    shard_size: int = 10_000
    """Postures per compressed shard file."""
    chunk_size: int = 500
    """Postures per work item sent to a worker (progress-bar granularity)."""


@dataclass(frozen=True)
class ModelParams:
    """Sizes of G, E, D (paper, network-design table). Defaults are the paper's; the CPU profile
    in params.yaml shrinks them (documented there)."""

    trunk: tuple[int, ...] = (256, 512, 1024, 1024, 1024, 1024, 1024)
    """Output widths of FC layers 1..7 of each trunk (the 8th maps to 6 outputs, or 1 for D)."""
    gated: tuple[int, ...] = (3, 4, 5)
    """1-based trunk layers whose outputs are multiplied by FC_obs-1..3 (paper: 3rd, 4th, 5th)."""
    conv_channels: tuple[int, ...] = (4, 4, 8, 8, 16)
    """Channels of the five 3x3 convs (avg-pool after the 2nd, 4th and 5th): 16*7*10 = 1120."""
    obs_width: int = 1024
    """Width of FC_obs-0 (1120 -> obs_width), the input of the three FC_obs heads."""
    spectral_norm: bool = True
    """Spectral norm on trunk layers 2..7 (paper: yes)."""
    negative_slope: float = 0.2
    """LeakyReLU slope (not given in the paper; 0.2 as in DCGAN/SNGAN)."""
    residual: bool = False
    """G(z, c) = z + r(z, c) and E(theta, c) = theta + r(theta, c) (paper: no, a plain map)."""
    encoder_margin: float | None = None
    """None: linear E output (paper). m >= 0: E = m + (1 - 2m) * sigmoid(.), codes kept off the
    faces of the latent cube."""
    batch_norm: bool = True
    """BN in the condition branch (paper). With K distinct conditions per batch it normalises
    each image's features against the batch's other K - 1 (near-identical) images, so small K
    trains features that eval-mode running statistics do not reproduce."""
    standardize_depth: bool = False
    """Extension: standardise depth pixels by the training images' per-pixel mean and std (fixed
    at the start of training, stored in the checkpoint), so that the few pixels in which the
    conditions differ reach the convs at O(1) scale without BN."""

    kind: str = "mlp"
    """``mlp``: G and E are two trunks (paper). ``flow`` (extension, issue 11): G is a conditional
    neural spline flow, a bijection of the latent cube onto the joint cube, and E is exactly its
    inverse, so every code's posture is reachable and every posture reconstructs to itself
    (``trunk``, ``gated``, ``spectral_norm``, ``residual``, ``encoder_margin`` unused; the
    condition branch is the same)."""
    flow_transforms: int = 6
    """Extension (``kind: flow``): coupling transforms (halves alternate)."""
    flow_bins: int = 16
    """Extension (``kind: flow``): bins of each monotonic rational-quadratic spline."""
    flow_hidden: tuple[int, ...] = (128, 128)
    """Extension (``kind: flow``): hidden widths of each coupling's hyper network."""
    flow_context: int = 64
    """Extension (``kind: flow``): width of the condition-branch head fed to every coupling."""

    def validate(self) -> None:
        if self.kind not in ("mlp", "flow"):
            raise InputError(f"params key model.kind: expected 'mlp' or 'flow', got {self.kind!r}")
        if self.flow_transforms < 1 or self.flow_bins < 2 or self.flow_context < 1:
            raise InputError(
                "params keys model.flow_transforms / flow_bins / flow_context: expected >= 1, "
                f">= 2, >= 1, got {self.flow_transforms}, {self.flow_bins}, {self.flow_context}"
            )
        if not self.flow_hidden or min(self.flow_hidden) < 1:
            raise InputError(
                f"params key model.flow_hidden: expected positive widths, got {self.flow_hidden}"
            )
        if len(self.trunk) < 2 or min(self.trunk) < 1:
            raise InputError(
                f"params key model.trunk: expected >= 2 positive widths, got {self.trunk}"
            )
        if len(self.gated) != 3 or not all(1 <= g <= len(self.trunk) for g in self.gated):
            raise InputError(
                f"params key model.gated: expected 3 layer numbers in 1..{len(self.trunk)}, "
                f"got {self.gated}"
            )
        if len(self.conv_channels) != 5 or min(self.conv_channels) < 1:
            raise InputError(
                f"params key model.conv_channels: expected 5 positive channel counts, "
                f"got {self.conv_channels}"
            )
        if self.encoder_margin is not None and not 0.0 <= self.encoder_margin < 0.5:
            raise InputError(
                f"params key model.encoder_margin: expected null or in [0, 0.5), "
                f"got {self.encoder_margin}"
            )


@dataclass(frozen=True)
class TrainParams:
    """The ``train`` stage (paper §Method, §Network Design; defaults are the paper's values
    where it gives one). Keys marked "extension" are not in the paper (off at their default)."""

    steps: int = 200_000
    """Optimiser steps (G/E updates) of the ``full`` variant (paper: not given; 3-4 GPU days)."""
    ablation_steps: int | None = None
    """Steps of the ``no_map`` / ``no_col`` variants; None = ``steps`` (trained alike)."""
    batch_size: int = 256
    """Free (posture, condition) pairs per step; as many colliding pairs for L_col."""
    conditions_per_batch: int = 16
    """Distinct training conditions per batch (their features are computed once each)."""
    lr: float = 1e-4
    """Adam learning rate of G, E and D (paper: not given)."""
    betas: tuple[float, ...] = (0.5, 0.999)
    """Adam betas (GAN practice; paper: not given)."""
    lr_schedule: str = "constant"
    """``constant`` or ``cosine`` (decay to ``lr_final_fraction`` * lr over the run)."""
    lr_final_fraction: float = 0.05
    """Final lr as a fraction of ``lr`` under the cosine schedule."""
    d_steps: int = 1
    """Discriminator updates per G/E update."""
    gan_loss: str = "nonsaturating"
    """Generator's GAN term: ``nonsaturating`` (-log D(G(z))) or ``minimax`` (log(1 - D(G(z))))."""
    lambda_gan: float = 1.0
    """lambda_GAN (paper: 1)."""
    lambda_rec: float = 100.0
    """lambda_rec (paper: 100)."""
    lambda_map: float = 10.0
    """lambda_map (paper: 10)."""
    lambda_col: float = 100.0
    """lambda_col for colliding postures that do not touch the shelf (paper: 100)."""
    lambda_col_shelf: float = 1000.0
    """lambda_col for postures that collide with the shelf (paper: 1000)."""
    clearance_switch: float = 0.10
    """Free postures nearer than this to the shelf (m) get lambda_rec = lambda_map = 0 (paper)."""
    switch_rec: bool = True
    """Apply the clearance switch to L_rec too (paper: yes); False = to L_map only (extension)."""
    region_fraction: float = 0.0
    """Extension: share of each batch's free postures drawn with the flange in or near the
    start/goal regions (paper: 0, uniform)."""
    line_fraction: float = 0.0
    """Extension: share of G's z drawn on latent lines between encoded region postures."""
    lambda_line: float = 0.0
    """Extension: weight of a collision-classifier penalty on G(z) for z on those lines."""
    lambda_map_final: float | None = None
    """Extension: lambda_map decays (cosine) to this by the end of the run; None = constant."""
    col_warmup_steps: int = 0
    """Extension: lambda_GAN and lambda_col ramp up linearly over these first steps."""
    line_start_step: int = 0
    """Extension (curriculum): the line penalty (lambda_line) is off before this step..."""
    line_ramp_steps: int = 0
    """...and ramps up linearly over this many steps after it (0: full weight at once)."""
    line_encoder_grad: bool = False
    """Extension (curriculum): the line penalty's gradient reaches E through the line's ends
    (False: E(start), E(goal) are constants of the penalty, as before)."""
    hardneg_every: int = 0
    """Extension (real-checker hard negatives, ``learning/hard_negatives.py``): every this many
    steps, latent lines between encoded region postures of the batch's conditions are checked
    with MuJoCo and the colliding codes kept in a per-condition replay buffer. 0 = off."""
    hardneg_pairs: int = 8
    """Hard negatives: region-posture pairs (lines) per batch condition per mining step."""
    hardneg_points: int = 32
    """Hard negatives: interior codes checked per line."""
    hardneg_buffer: int = 512
    """Hard negatives: replay-buffer capacity per training condition."""
    hardneg_fraction: float = 0.25
    """Hard negatives: buffer entries per step, as a share of batch_size (D's L_col on their
    postures, G's GAN term on their codes)."""
    lambda_hardneg_d: float = 1.0
    """Hard negatives: factor on the L_col switch weight of the buffer's postures in D's loss."""
    lambda_hardneg_g: float = 1.0
    """Hard negatives: weight of G's GAN term -log D(G(z_hard, c)) on the buffer's codes."""
    lambda_hardneg_push: float = 0.0
    """Hard negatives (issue 24): weight of G's real-checker term on the buffer's codes, the
    hinge of the linearised contact deficit max(0, s + grad s . (G(z_hard, c) - x_mined)), in m
    (``hard_negatives.contact_push``). 0 = off (nothing of it is computed)."""
    hardneg_push_m: float = 0.01
    """Hard negatives: the push term's target distance (m): every contact closer than this
    counts in the deficit s (self, shelf and floor pairs alike)."""
    lambda_path: float = 0.0
    """Extension (path distillation): weight of L_path = mean ||G(E(s) + t(E(g) - E(s))) -
    target(t)||^2 (scaled joints) over the ``path_targets`` curves; gradients into G and E."""
    path_batch: int = 64
    """Path distillation: target curves per step (drawn from the batch's conditions)."""
    path_end_weight: float = 10.0
    """Path distillation: weight of the two end points (t = 0, 1) against 1 for the interior."""
    path_graze_weight: float = 0.0
    """Path distillation (issue 24, session 16): extra weight of a target curve that comes close
    to the shelf. A curve whose 17 points keep a clearance c (m, the minimum) counts
    1 + path_graze_weight * max(0, 1 - c / path_graze_m) in the mean over the batch's curves
    (lines fail where their targets graze: 25.7 % free within 1 cm, 82.3 % at >= 5 cm). 0: off;
    in [-1, 0): grazing targets count less (0 at contact for -1)."""
    path_graze_m: float = 0.05
    """Path distillation: the clearance (m) at and above which a target curve gets weight 1."""
    path_sampling: str = "fixed"
    """Path distillation: where on the latent line G meets the target curve. ``fixed``: at the
    target's own points t = j / (points - 1). ``stratified`` (issue 22): the ends plus one random
    t in each of points - 2 equal strata of (0, 1), redrawn every step, the target evaluated
    there (its quadratic Bezier control recovered from the points); with fixed points G is free
    between them and bends sharply in the first and last 1/16 of a line (half of the straight
    lines' sum ||a||^2 sits in their first and last 10 of 200 waypoints)."""
    lambda_smooth: float = 0.0
    """Extension (issue 22): weight of L_smooth = (W - 2) * mean ||G(z(t + h)) - 2 G(z(t)) +
    G(z(t - h))||^2 (scaled joints) on the path-distillation lines z(t), h = 1 / (W - 1) with W =
    ``smooth_waypoints``: an estimate of a W-waypoint line's sum ||a||^2, the quantity Table 2
    optimises, taken at both ends (t = h, 1 - h, where the flow's lines bend most) and at
    ``smooth_triplets`` random t per line. Needs ``lambda_path`` > 0 (its lines)."""
    smooth_triplets: int = 2
    """L_smooth: random triplet centres per line, besides the two at the ends."""
    smooth_waypoints: int = 200
    """L_smooth: waypoints of the lines whose sum ||a||^2 it estimates (plan.steps)."""
    seed: int = 0
    """Seed of the weights, the batches and z."""
    validate_every: int = 1000
    """Steps between validations with the real collision checker (and a final one)."""
    validation_conditions: int = 8
    """Test conditions used by the validation (evenly spaced over the 110)."""
    validation_samples: int = 256
    """Uniform z per validation condition (and free postures for the reconstruction errors)."""
    checkpoint_every: int = 1000
    """Steps between resume checkpoints (checkpoints/<variant>/resume.pt)."""
    quality_conditions: int = 110
    """Test conditions of the final quality figures in metrics/train/<variant>.json (0: skip)."""
    select_every: int = 0
    """Extension (issue 24): steps between best-snapshot selections (and one at the end); the
    saved model.pt is the networks at the best straight-line success on ``select_conditions``
    training conditions held out of the training data (ties: the earlier step). 0: off (nothing
    held out, the run as without the key)."""
    select_conditions: int = 48
    """Training conditions held out for the selection when ``select_every`` > 0, evenly spaced
    over the dataset's (of 138); they are left out of every batch and path-distillation target."""
    select_queries: int = 3
    """Straight-line queries per selection condition (distinct region pairs, 1-6; the line
    success of learning/quality.py's (c) over all of them is the selection score)."""
    select_metric: str = "line"
    """The selection score: ``line``, learning/quality.py's (c) (the line free at its 200
    waypoints, both ends within 5 cm); ``dense``, the same line also free at every posture of
    the dense check (no joint moving more than 0.01 rad between checked postures; issue 24,
    session 11: the same curve as ``line``, every line success there being densely free);
    ``candidates``, the planner's candidate pass (``Planner.propose``, K = 16, the default
    ``plan`` params) finds a densely free curve with both ends within 5 cm: the timing race's
    Ours w/o CAG, K = 16 (the snapshot ``line`` picked at step 1500 had its K = 16 candidates
    less often densely free, 57.6 against 84.8 %)."""
    ema_decay: float = 0.0
    """Extension (issue 24, session 12): model.pt holds an exponential moving average of G's and
    E's weights (``torch.optim.swa_utils`` EMA, this decay per step; 0.999: a horizon of ~1,000
    steps) instead of the last step's; D and the optimisers train as without it. 0: off (the run
    as without the key). Not with ``select_every`` (which snapshots the live weights)."""
    threads: int = 1
    """torch intra-op threads (two single-thread runs use 2 cores best)."""
    device: str = "cpu"
    """torch device of the networks: ``cpu``, ``cuda``, or ``auto`` (cuda when available)."""

    def validate(self) -> None:
        if self.device not in ("cpu", "cuda", "auto"):
            raise InputError(
                f"params key train.device: expected cpu, cuda or auto, got {self.device!r}"
            )
        positive = {
            "steps": self.steps,
            "batch_size": self.batch_size,
            "conditions_per_batch": self.conditions_per_batch,
            "d_steps": self.d_steps,
            "validate_every": self.validate_every,
            "validation_conditions": self.validation_conditions,
            "validation_samples": self.validation_samples,
            "checkpoint_every": self.checkpoint_every,
            "threads": self.threads,
            "hardneg_pairs": self.hardneg_pairs,
            "hardneg_points": self.hardneg_points,
            "hardneg_buffer": self.hardneg_buffer,
            "path_batch": self.path_batch,
        }
        for key, value in positive.items():
            if value < 1:
                raise InputError(f"params key train.{key}: expected >= 1, got {value}")
        if self.ablation_steps is not None and self.ablation_steps < 1:
            raise InputError("params key train.ablation_steps: expected null or >= 1")
        if self.lr_schedule not in ("constant", "cosine"):
            raise InputError(
                f"params key train.lr_schedule: expected constant or cosine, "
                f"got {self.lr_schedule!r}"
            )
        if self.lambda_smooth < 0 or self.smooth_triplets < 0 or self.smooth_waypoints < 3:
            raise InputError(
                "params keys train.lambda_smooth >= 0, smooth_triplets >= 0, smooth_waypoints >= 3"
                f": got {self.lambda_smooth}, {self.smooth_triplets}, {self.smooth_waypoints}"
            )
        if self.path_sampling not in ("fixed", "stratified"):
            raise InputError(
                f"params key train.path_sampling: expected fixed or stratified, "
                f"got {self.path_sampling!r}"
            )
        if self.gan_loss not in ("nonsaturating", "minimax"):
            raise InputError(
                f"params key train.gan_loss: expected nonsaturating or minimax, "
                f"got {self.gan_loss!r}"
            )
        for key in ("line_start_step", "line_ramp_steps", "hardneg_every"):
            if getattr(self, key) < 0:
                raise InputError(f"params key train.{key}: expected >= 0, got {getattr(self, key)}")
        if not self.path_graze_m > 0:
            raise InputError(
                f"params key train.path_graze_m: expected > 0 (m), got {self.path_graze_m}"
            )
        if not self.path_graze_weight >= -1.0:
            raise InputError(
                f"params key train.path_graze_weight: expected >= -1, got {self.path_graze_weight}"
            )
        if not 0.0 < self.hardneg_push_m < 0.15:
            raise InputError(
                "params key train.hardneg_push_m: expected a distance in (0, 0.15) m (the "
                f"scene's contact margin), got {self.hardneg_push_m}"
            )
        for key in (
            "lambda_hardneg_d",
            "lambda_hardneg_g",
            "lambda_hardneg_push",
            "lambda_path",
            "path_end_weight",
        ):
            if getattr(self, key) < 0:
                raise InputError(f"params key train.{key}: expected >= 0, got {getattr(self, key)}")
        for key in ("region_fraction", "line_fraction", "hardneg_fraction"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise InputError(
                    f"params key train.{key}: expected in [0, 1], got {getattr(self, key)}"
                )
        if len(self.betas) != 2:
            raise InputError(f"params key train.betas: expected two numbers, got {self.betas}")
        if self.select_every < 0:
            raise InputError(
                f"params key train.select_every: expected >= 0 (0: off), got {self.select_every}"
            )
        if self.select_conditions < 1:
            raise InputError(
                f"params key train.select_conditions: expected >= 1, got {self.select_conditions}"
            )
        if self.select_metric not in ("line", "dense", "candidates"):
            raise InputError(
                f"params key train.select_metric={self.select_metric!r}: expected line, dense or "
                "candidates"
            )
        if not 0.0 <= self.ema_decay < 1.0:
            raise InputError(
                f"params key train.ema_decay: expected in [0, 1) (0: off), got {self.ema_decay}"
            )
        if self.ema_decay > 0 and self.select_every:
            raise InputError(
                "params keys train.ema_decay and train.select_every: expected one of them 0 "
                "(the selection snapshots the live weights, not their average)"
            )
        if not 1 <= self.select_queries <= 6:
            raise InputError(
                "params key train.select_queries: expected 1-6 (one per region pair), "
                f"got {self.select_queries}"
            )


@dataclass(frozen=True)
class PathTargetsParams:
    """Extension (issue 11, path distillation): the ``path_targets`` stage. Region-to-region
    queries on the training conditions, each answered by the shortest free of ``candidates``
    random quadratic Bézier curves in joint space (``planning/bezier.py``); the train stage pulls
    G's latent lines towards them when ``train.lambda_path`` > 0."""

    per_condition: int = 6
    """Queries per training condition and round (distinct region pairs, at most 6)."""
    rounds: int = 3
    """Rounds of queries, seeded ``seed + round`` (so per_condition x rounds per condition)."""
    seed: int = 100
    """Seed of the queries and curves (differs from the queries stage's, so Table 1's train
    queries are not the targets)."""
    candidates: int = 64
    """Curves per query: the straight line and candidates - 1 random control points."""
    steps: int = 200
    """Postures per curve (all checked, as in Table 1)."""
    points: int = 17
    """Target postures kept per curve, evenly in the curve parameter, ends included."""
    max_conditions: int | None = None
    """Only the first n training conditions (tiny profile); None = all 138."""
    controls: str = "random"
    """Where the candidate curves' control points come from. ``random``: per query, uniform in
    the joint ranges, and the target is the query's shortest free curve. ``shared``: one set of
    candidates - 1 control points per unordered region pair, the same for every query of that
    pair on every condition, and the targets are chosen by a greedy cover (the control point free
    for most of the pair's queries first), so neighbouring queries get the same control point.
    ``shared_offset``: the same with shared offsets d from the straight line's midpoint (control
    = (start + goal) / 2 + d, d uniform in +-half the joint ranges; curves leaving the joint
    ranges do not count as free). Issue 11: random targets are noisy between neighbouring
    queries, which the flow cannot fit (path RMS flat at ~0.19)."""

    def validate(self) -> None:
        if self.controls not in ("random", "shared", "shared_offset"):
            raise InputError(
                "params key path_targets.controls: expected random, shared or shared_offset, "
                f"got {self.controls!r}"
            )
        if not 1 <= self.per_condition <= 6:
            raise InputError(
                f"params key path_targets.per_condition: expected 1..6, got {self.per_condition}"
            )
        for key in ("rounds", "candidates"):
            if getattr(self, key) < 1:
                raise InputError(f"params key path_targets.{key}: expected >= 1")
        if self.points < 2 or self.steps < self.points:
            raise InputError(
                "params key path_targets.points: expected 2 <= points <= steps, "
                f"got points {self.points}, steps {self.steps}"
            )


@dataclass(frozen=True)
class QueriesParams:
    """The ``queries`` stage: start/goal pairs per grid condition (paper §Evaluation of
    Adaptability; regions in ``regions.py``)."""

    per_condition: int = 3
    """Queries per condition (paper: 3): distinct region pairs drawn from the 6 possible."""
    seed: int = 0
    """Seed; each condition draws from SeedSequence([seed, grid index]) (independent of others)."""
    splits: tuple[str, ...] = ("train", "test", "unused")
    """Grid splits that get queries (unused = the extra held-out set)."""
    max_conditions: int | None = None
    """Only the first n conditions of each split (grid order); None = all (tiny profile: few)."""
    obstacle_margin: float = 0.05
    """Start/goal distance (m) to the shelf, floor and pedestal (paper: at least 5 cm)."""
    self_margin: float = 0.02
    """Start/goal distance (m) between non-adjacent links (5 cm is unsatisfiable on the UR5e)."""
    max_samples: int = 200_000
    """Uniform draws per condition before a region counts as unreachable (error)."""
    batch: int = 4096
    """Uniform draws per FK batch of the rejection sampler."""

    def validate(self) -> None:
        if not 1 <= self.per_condition <= 6:
            raise InputError(
                f"params key queries.per_condition: expected 1..6 (distinct pairs of 4 regions), "
                f"got {self.per_condition}"
            )
        for split in self.splits:
            if split not in ("train", "test", "unused"):
                raise InputError(
                    f"params key queries.splits: {split!r} is not one of train, test, unused"
                )
        if self.max_conditions is not None and self.max_conditions < 1:
            raise InputError("params key queries.max_conditions: expected null or >= 1")
        if self.max_samples < 1 or self.batch < 1:
            raise InputError("params keys queries.max_samples/batch: expected >= 1")


@dataclass(frozen=True)
class EvaluateParams:
    """The ``evaluate`` stage: straight latent lines (paper Table 1) and the wrong condition."""

    steps: int = 200
    """Postures per latent straight line (paper: 200)."""
    success_threshold: float = 0.05
    """Flange reconstruction error (m) below which start and goal count as reached (paper: 5 cm)."""
    dense_max_step: float = 0.01
    """Joint step (rad) of the dense re-check of successful paths between the 200 postures."""
    wrong_condition: bool = True
    """Also plan every test query with the mismatched depth image (paper: -18.5 points)."""
    rerun_episodes: int = 6
    """Test episodes per variant recorded to logs/rerun (alternately successes and failures;
    one ~2.6 MB .rrd each, the robot meshes dominate)."""
    threads: int = 1
    """torch intra-op threads."""

    def validate(self) -> None:
        if self.steps < 2:
            raise InputError(f"params key evaluate.steps: expected >= 2, got {self.steps}")
        if self.success_threshold <= 0 or self.dense_max_step <= 0:
            raise InputError("params keys evaluate.success_threshold/dense_max_step: expected > 0")
        if self.rerun_episodes < 0 or self.threads < 1:
            raise InputError("params keys evaluate.rerun_episodes >= 0, evaluate.threads >= 1")


@dataclass(frozen=True)
class CurvesParams:
    """Extension (issue 11): the ``curves`` stages, Table 1's K columns. Per test query the
    first collision-free of K candidates (the straight latent line and K - 1 quadratic Bézier
    curves through seeded control points), judged by Table 1's rule; the joint-space baseline
    the same with G = E = identity. The reconstruction threshold: ``evaluate.success_threshold``."""

    candidates: tuple[int, ...] = (16, 64)
    """The K columns (each >= 1): the first K of the max(candidates) candidates, nested; K = 1
    (the straight line, Table 1's Test column) is always reported too."""
    seed: int = 0
    """Seed of the control points (``latent.candidate_controls``), the same for every query."""
    steps: int = 200
    """Postures per candidate, every one checked (Table 1's rule, ``evaluate.steps``)."""
    chunk: int = 16
    """Candidates decoded and checked together (coarse postures first); the next chunk only
    when none of these is free."""
    threads: int = 1
    """torch intra-op threads."""

    def validate(self) -> None:
        if not self.candidates or min(self.candidates) < 1:
            raise InputError(
                f"params key curves.candidates: expected a non-empty list of K >= 1, "
                f"got {list(self.candidates)}"
            )
        if self.steps < 2:
            raise InputError(f"params key curves.steps: expected >= 2, got {self.steps}")
        if self.chunk < 1 or self.threads < 1:
            raise InputError(
                f"params keys curves.chunk, curves.threads: expected >= 1, "
                f"got {self.chunk}, {self.threads}"
            )


@dataclass(frozen=True)
class TrajectoryParams:
    """Time parameterisation (SPEC §5): TOPP-RA under the UR5e's limits, verified on samples."""

    velocity_limit: float = 3.141592653589793
    """Joint speed limit (rad/s), every joint: 180 deg/s (UR5e user manual, technical specs)."""
    acceleration_limit: float = 5.0
    """Joint acceleration limit (rad/s^2): UR publishes none; 5 rad/s^2 is SPEC §5's choice."""
    sample_rate_hz: float = 500.0
    """Sampling rate of the trajectory (UR e-Series control rate, 500 Hz)."""
    collision_step: float = 0.01
    """Dense re-check of the samples: no joint moves more than this (rad) between checks."""
    limit_tolerance: float = 1e-6
    """Relative tolerance on the sampled speed/acceleration limits (|q'| <= limit x (1 + tol))."""
    knot_step: float = 0.05
    """Largest joint step (rad) between spline knots; halved when the spline leaves the path."""
    max_refinements: int = 16
    """Re-timings / knot halvings before a path counts as impossible to time."""
    clearance: float = 0.01
    """Clearance margin (m): every sample keeps at least this distance to the shelf, the floor
    and the pedestal (MuJoCo's exact distances); the planners plan under the same margin, and
    start/goal postures closer than it are refused (calibration and tracking error of a real
    UR5e)."""
    smoothing: float = 2.0
    """Gaussian smoothing of the knots before TOPP-RA, standard deviation in knots (0: off); kept
    only where the smoothed polyline keeps the clearance (else half of it, else none). Removes
    the generator's wiggles that made the time-optimal accelerations switch sign many times a
    second."""
    parametrizer: str = "spline"
    """toppra parametrizer of the timed path: ``spline`` (C2 in time, bounded jerk) or
    ``const_accel`` (piecewise-constant path acceleration: bang-bang joint accelerations)."""

    def validate(self) -> None:
        for key in ("velocity_limit", "acceleration_limit", "sample_rate_hz", "collision_step"):
            if not getattr(self, key) > 0:
                raise InputError(f"params key trajectory.{key}: expected > 0")
        if not 0 <= self.limit_tolerance < 0.1 or not self.knot_step > 0:
            raise InputError("params keys trajectory.limit_tolerance in [0, 0.1), knot_step > 0")
        if self.max_refinements < 0:
            raise InputError("params key trajectory.max_refinements: expected >= 0")
        if self.parametrizer not in ("spline", "const_accel"):
            raise InputError(
                f"params key trajectory.parametrizer={self.parametrizer!r}: "
                "expected spline or const_accel"
            )
        if not 0.0 <= self.smoothing <= 50.0:
            raise InputError(
                f"params key trajectory.smoothing={self.smoothing!r}: expected [0, 50]"
            )
        if not 0.0 <= self.clearance < 0.15:
            raise InputError(
                f"params key trajectory.clearance={self.clearance!r}: expected [0, 0.15) m"
            )


@dataclass(frozen=True)
class PlanParams:
    """How one query is answered (``latentcgan plan``, the ``export`` stage); paper values."""

    variant: str = "full"
    """The one model variant every planning consumer uses (issue 11: the best one): the
    ``optimize``, ``timing`` and ``export`` stages and ``latentcgan plan``'s default ``--model``
    (models/<variant>/model.pt)."""
    steps: int = 200
    """Waypoints of the latent path (paper: 200)."""
    iterations: int = 500
    """Adam iterations when an objective is optimised (paper: 500-2,500); learning rate,
    schedule and the mix weights are ``planning.plan_latent``'s defaults (paper alpha = beta =
    0.5)."""
    timeout_s: float = 60.0
    """RRT-Connect / CAG time cap per query (paper: 60 s = failure)."""
    seed: int = 0
    """OMPL seed (RRT-Connect and CAG are repeatable with it)."""
    retime_repairs: int = 2
    """CAG repairs of a timed curve that collides where the path grazes an obstacle, then
    re-timed (0: such a query fails)."""
    retime_margin: float = 0.005
    """Clearance (m) to shelf, floor and pedestal that those repairs keep on top of
    ``trajectory.clearance``."""
    candidates: int = 16
    """Candidate latent curves per query (the straight line + K - 1 Bézier curves, one G
    call); the best collision-free one is used, CAG only when none is (1 = the paper)."""
    candidate_seed: int = 0
    """Seed of the Bézier control points (the same curves for every query)."""
    dense_candidates: int = 4
    """Candidates free at their coarse waypoints that G generates in full and the dense check
    tries, best ranked first (one G call per 4); when none of them is free, the query goes to
    the repair (measured, issue 23: a free candidate, when any, was the first or second)."""
    candidate_rank: str = "joint"
    """Objective None: how the candidates free at their coarse waypoints are ranked, on those
    waypoints: ``joint`` (joint-space length) or ``flange`` (the flange's path length along
    them, one forward kinematics per waypoint). Issue 23, session 11, 36 off-grid queries
    (``benchmarks/offgrid_plan.py --conditions 6 --seed 13 --plan-rows candidate_rank=flange``):
    ``flange`` gave joint length 0.998 x RRT-Connect's (``joint``: 0.897), duration 0.99 (0.90)
    and no shorter flange path (1.05 against 1.02): not the default."""
    shorten: str = "shortcut"
    """How the found path is shortened (objective none or ``length`` only; issue 23):
    ``shortcut`` (ours: greedy farthest reach + random shortcuts, densely checked), ``ompl``
    (OMPL's PathSimplifier, what RRT-Connect gets) or ``none`` (the paper: CAG's window only)."""
    shorten_objectives: tuple[str, ...] = (
        "none",
        "length",
        "velocity",
        "acceleration",
        "jerk",
        "mix",
    )
    """The objectives whose final path is shortened (``shorten``; ``none``: objective None); the
    others go to the timing as the optimisation left them (G's waypoints). Issue 23, session 16
    (``benchmarks/offgrid_plan.py``, 48 queries off the grid): unshortened, the velocity /
    acceleration / mix paths lasted 4.6-4.9 s against 2.9 s for objective None and were worse
    than None's by their own criterion on the final path (arc-length resampled)."""
    smooth_objectives: tuple[str, ...] = ("velocity", "acceleration", "jerk", "mix")
    """The objectives whose (shortened) final path is smoothed in joint space
    (``jerk_smoothing``); the jerk-limited timing (``jerk_filter_s``) stays objective jerk's.
    Session 16: shortened and smoothed, Σ‖a‖² of the final path x0.12 of objective None's at
    duration x0.96."""
    shorten_budget_s: float | None = 0.025
    """Wall-clock budget of the shortening per query (s); it stops with what it has. ``null``:
    no clock, only its counted work (greedy pass, 16 shortcuts, 2 corner roundings), so the
    path depends on the inputs alone, not on the machine's load (the export stage's setting:
    every wall-clock budget of this section makes the same query's result load-dependent)."""
    repair: str = "auto"
    """When no candidate is free: ``auto`` (CAG unless the best candidate has more than
    ``repair_max_stretches`` colliding stretches, CAG bounded by ``repair_budget_s``, then a
    direct start -> goal RRT-Connect), ``cag`` (CAG with the paper's cap alone, then direct)
    or ``direct`` (RRT-Connect start -> goal at once)."""
    repair_max_stretches: int = 2
    """``repair: auto``: more colliding stretches than this -> direct RRT-Connect."""
    repair_max_span: float = 0.5
    """``repair: auto``: colliding stretches spanning more than this together (rad, the largest
    joint move between each stretch's free ends, summed) -> direct RRT-Connect (measured: the
    flow's end stretches span 0.8-2 rad, where a bridge costs what start -> goal does)."""
    direct_simplify: bool = True
    """The direct start -> goal RRT-Connect of the repair gets OMPL's simplification, as the
    RRT-Connect baseline does, before the whole path is shortened (issue 23, session 10: on
    RRT-Connect's raw paths our shortcut reached flange 1.12 m with no clock where OMPL's
    simplification gives 1.058, reports/shortening.md; in the race the direct fallback's paths
    were 1.16 x RRT-Connect's). False: the raw path goes to the shortening alone (cheaper)."""
    shorten_direct: bool = False
    """Shorten (``plan.shorten``) a direct RRT-Connect path that OMPL has simplified too
    (``direct_simplify``). False (issue 23, session 11): it goes out as OMPL simplified it, as
    the RRT-Connect baseline's does (measured in session 10: our shortcut after OMPL's left
    every paired length ratio at 1.000 on 80 such paths and cost its 25 ms budget)."""
    detour_restart: float = 0.0
    """A final path (objective none, ``length``, ``jerk``: the shortened ones) whose joint-space
    length is more than this times the straight joint distance start -> goal is raced against a
    direct start -> goal RRT-Connect (seeded, simplified, within ``detour_budget_s``), and the
    one shorter in joint space is kept (issue 23: off-grid, some free candidates are detours no
    shortcut straightens). 0: off (the default). Issue 23, session 11, 24 + 36 off-grid queries
    at seeds 11 and 13 (``benchmarks/offgrid_plan.py --plan-rows detour_restart=...``): at 1.5
    the flange length fell from 0.97 / 0.96 to 0.92 / 0.90 of RRT-Connect's (ratio of medians),
    the duration did not change, but the mean planning time rose from 0.62 / 0.57 to 0.76 /
    0.86 of RRT-Connect's (target 0.75): most paths that long are not detours RRT-Connect
    beats; at 2.0 nothing was restarted on those sets."""
    detour_budget_s: float = 0.5
    """Time cap (s) of that RRT-Connect call; when it finds nothing in time the path is kept."""
    repair_budget_s: float | None = 0.05
    """``repair: auto``: time CAG may spend on the stretches before the direct RRT-Connect (s;
    about one RRT-Connect solve here, so the worst case is the candidates + CAG's budget + one
    RRT-Connect call; ``null``: no limit but ``timeout_s``)."""
    optimize_form: str = "basis"
    """How ``plan(objective=...)`` optimises the chosen candidate (issue 22,
    ``planning.path_optimizer``): ``basis`` (ours: the curve plus ``optimize_bases`` smooth
    sine bases per latent dimension, L-BFGS), ``basis+waypoints`` (that, then L-BFGS on every
    interior waypoint from its result: best on the jagged flow models, twice the time) or
    ``waypoints`` (the paper: Adam on every interior waypoint, ``iterations`` steps at lr
    3e-4)."""
    optimize_bases: int = 8
    """Sine bases per latent dimension of the ``basis`` form."""
    optimize_iterations: int = 20
    """L-BFGS iterations of the ``basis`` form (it stops earlier when converged)."""
    optimize_budget_s: float | None = 0.05
    """Wall-clock budget of the optimisation per query (s); it stops at the last completed
    iterate, then the result is densely verified (a colliding one falls back). ``null``: only
    ``optimize_iterations`` and the convergence test stop it. 0.05 (was 0.2; issue 23, session
    16): once the final path is shortened and smoothed, 48 off-grid queries gave the same
    motions at 0.05 s, 0.2 s and no iteration at all (RMS jerk, duration, the final path's
    costs within noise), and 0.2 s was most of an objective's planning time. At 0.05 s the
    L-BFGS often completes no iteration on this CPU (one evaluation of G's 200 waypoints with
    its gradient ~20-30 ms; ``latentcgan plan`` then prints +0.0 %): the named objectives'
    motions come from the shortening and smoothing. A user criterion has its own budget,
    :attr:`criterion_budget_s`."""
    criterion_budget_s: float | None = 0.2
    """:attr:`optimize_budget_s` for a user criterion (a callable ``objective``): its path is
    not shortened or smoothed, so the optimisation is all it gets (0.2 s: the budget of every
    objective before session 16). ``null``: no clock."""
    optimize_collision_weight: float = 0.0
    """When no candidate is free: weight of the discriminator's collision term added to the
    objective; a path it frees needs no repair (0: the objective alone, then the repair). Off
    by default: on the test lines it frees 14 of 29 at 10 with 20 L-BFGS iterations
    (``benchmarks/optimizer_forms.py``), but within the 0.2 s budget it freed none of the 8
    fewest-colliding candidates of 10 off-grid queries (issue 22)."""

    jerk_smoothing: float = 100.0
    """Objective ``jerk``: weight of Σ‖Δ³q‖² against Σ‖q - q0‖² in the joint-space smoothing of
    the shortened path (``planning.smoothing.smooth_jerk``, knots 0.05 rad; then weight / 10,
    / 100 where it collides); 0: off. Issue 22: 10-20 % lower executed RMS jerk."""
    jerk_filter_s: tuple[float, ...] = (0.1, 0.05)
    """Objective ``jerk``: widths (s) of the box filters TOPP-RA's time scaling s(t) passes
    through (``trajectory.time_parameterise(jerk_filter_s=...)``), a jerk-limited timing of the
    same curve; the motion lasts up to their sum longer than the time-optimal one. (): the
    time-optimal timing. Issue 22: RMS jerk x 0.4 at a duration ~x 1.0 (fewer limit
    re-timings)."""

    def validate(self) -> None:
        if not self.jerk_smoothing >= 0:
            raise InputError(f"params key plan.jerk_smoothing={self.jerk_smoothing}: expected >= 0")
        if any(not 0 < w <= 1.0 for w in self.jerk_filter_s):
            raise InputError(
                f"params key plan.jerk_filter_s={list(self.jerk_filter_s)}: expected widths in "
                "(0, 1] s"
            )
        if self.optimize_form not in ("basis", "basis+waypoints", "waypoints"):
            raise InputError(
                f"params key plan.optimize_form={self.optimize_form!r}: expected basis, "
                "basis+waypoints or waypoints"
            )
        if self.optimize_bases < 1 or self.optimize_iterations < 0:
            raise InputError("params keys plan.optimize_bases >= 1, optimize_iterations >= 0")
        if not self.optimize_collision_weight >= 0:
            raise InputError("params key plan.optimize_collision_weight: expected >= 0")
        for key in ("optimize_budget_s", "criterion_budget_s"):
            value = getattr(self, key)
            if value is not None and not value > 0:
                raise InputError(f"params key plan.{key}={value}: expected > 0 s or null")
        if self.steps < 2 or self.iterations < 0 or not self.timeout_s > 0:
            raise InputError("params keys plan.steps >= 2, iterations >= 0, timeout_s > 0")
        if self.candidates < 1:
            raise InputError(f"params key plan.candidates={self.candidates}: expected >= 1")
        if self.dense_candidates < 1:
            raise InputError(
                f"params key plan.dense_candidates={self.dense_candidates}: expected >= 1"
            )
        if self.candidate_rank not in ("joint", "flange"):
            raise InputError(
                f"params key plan.candidate_rank={self.candidate_rank!r}: expected joint or flange"
            )
        if self.shorten not in ("shortcut", "ompl", "none"):
            raise InputError(
                f"params key plan.shorten={self.shorten!r}: expected shortcut, ompl or none"
            )
        named = ("none", "velocity", "acceleration", "jerk", "mix", "length")
        for key in ("shorten_objectives", "smooth_objectives"):
            bad = [o for o in getattr(self, key) if o not in named]
            if bad:
                raise InputError(
                    f"params key plan.{key}: {bad} not objectives; expected names of {named}"
                )
        if self.repair not in ("auto", "cag", "direct"):
            raise InputError(
                f"params key plan.repair={self.repair!r}: expected auto, cag or direct"
            )
        if any(b is not None and not b >= 0 for b in (self.shorten_budget_s, self.repair_budget_s)):
            raise InputError("params keys plan.shorten_budget_s, repair_budget_s: expected >= 0")
        if not (self.detour_restart == 0 or self.detour_restart >= 1.0):
            raise InputError(
                f"params key plan.detour_restart={self.detour_restart}: expected 0 (off) or a "
                "ratio >= 1 (a path is never shorter than the straight joint distance)"
            )
        if not self.detour_budget_s > 0:
            raise InputError(
                f"params key plan.detour_budget_s={self.detour_budget_s}: expected > 0 s"
            )
        if self.repair_max_stretches < 0 or not self.repair_max_span >= 0:
            raise InputError(
                "params keys plan.repair_max_stretches, repair_max_span: expected >= 0"
            )


@dataclass(frozen=True)
class ExportParams:
    """The ``export`` stage: sample trajectories (MCAP) and their Rerun recordings."""

    conditions: int = 3
    """Test conditions (the first n with queries, grid order) whose queries are all exported."""
    planner: str = "latent"
    """``latent`` (the paper's planner with the ``full`` model) or ``rrtconnect``."""
    objectives: tuple[str, ...] = ("none", "mix")
    """Objectives per query for the latent planner: ``none`` = straight line, else Adam."""
    rrd: bool = True
    """Also write one .rrd per trajectory under logs/rerun/export/."""

    def validate(self) -> None:
        if self.conditions < 1:
            raise InputError("params key export.conditions: expected >= 1")
        if self.planner not in ("latent", "rrtconnect"):
            raise InputError("params key export.planner: expected latent or rrtconnect")
        allowed = ("none", "velocity", "acceleration", "jerk", "mix")
        if not self.objectives or any(o not in allowed for o in self.objectives):
            raise InputError(f"params key export.objectives: expected a list of {allowed}")


@dataclass(frozen=True)
class OptimizeParams:
    """The ``optimize`` stage (paper Table 2): Adam on latent paths of the test queries."""

    objectives: tuple[str, ...] = ("velocity", "acceleration", "jerk", "mix")
    """Objectives optimised, each from the straight latent line (paper: v, a, j, mix)."""
    steps: int = 200
    """Waypoints per latent path (paper: 200)."""
    iterations: int = 500
    """Adam iterations, all paths as one batch (paper: 500 to 2,500)."""
    lr: float = 3e-4
    """Adam learning rate on the latent waypoints (paper: not given; tuned, see planning.py)."""
    schedule: str = "cosine"
    """Learning-rate schedule over the iterations: ``cosine`` (to zero) or ``constant``."""
    alpha: float = 0.5
    """Weight of sum ||a||^2 in ``mix`` (paper: 0.5)."""
    beta: float = 0.5
    """Weight of sum ||j||^2 in ``mix`` (paper: 0.5)."""
    collision_weight: float = 1.0
    """Weight of the discriminator-logit collision term in the extra run; 0 skips that run."""
    collision_objective: str = "velocity"
    """Objective the collision term is added to (compared with the same objective alone)."""
    basis_form: str = "basis+waypoints"
    """Our form (issue 22, ``path_optimizer``): ``basis`` (the line + sine bases, L-BFGS) or
    ``basis+waypoints`` (then L-BFGS on every waypoint from its result; the best of
    ``benchmarks/optimizer_forms.py`` on the jagged flow models: v x0.78, a x0.88, j x0.83
    median where the basis alone gives x0.87, x1.00, x1.00)."""
    basis_bases: int = 8
    """Our form: sine bases per latent dimension."""
    basis_iterations: int = 20
    """Our form: L-BFGS iterations (strong Wolfe; it stops earlier when converged)."""
    basis_tol: float = 1e-3
    """Our form: stop when an iteration improves the summed relative cost by less than this."""
    basis_collision_weight: float = 10.0
    """Our form: weight of the same discriminator collision term on the colliding lines
    (``benchmarks/optimizer_forms.py``: 10 frees the most); 0 skips those runs."""
    dense_max_step: float = 0.01
    """Joint step (rad) of the dense collision check of every path before and after."""
    max_queries: int | None = None
    """Test queries used (the first n in grid order); None = all (paper: 330)."""
    batch_paths: int | None = None
    """Paths per Adam batch; None = all at once (lower it only if memory runs short)."""
    device: str = "cpu"
    """torch device of the optimisation: ``cpu``, ``cuda``, or ``auto`` (cuda when available)."""
    threads: int = 1
    """torch intra-op threads."""

    def validate(self) -> None:
        if self.basis_bases < 1 or self.basis_iterations < 0 or not self.basis_tol >= 0:
            raise InputError(
                "params keys optimize.basis_bases >= 1, basis_iterations >= 0, basis_tol >= 0"
            )
        if self.basis_form not in ("basis", "basis+waypoints"):
            raise InputError(
                f"params key optimize.basis_form={self.basis_form!r}: expected basis or "
                "basis+waypoints"
            )
        if not self.basis_collision_weight >= 0:
            raise InputError("params key optimize.basis_collision_weight: expected >= 0")
        allowed = ("velocity", "acceleration", "jerk", "mix")
        if not self.objectives or any(o not in allowed for o in self.objectives):
            raise InputError(f"params key optimize.objectives: expected a list of {allowed}")
        if self.collision_objective not in allowed:
            raise InputError(f"params key optimize.collision_objective: expected one of {allowed}")
        if self.steps < 4 or self.iterations < 0 or not self.lr > 0:
            raise InputError("params keys optimize.steps >= 4, iterations >= 0, lr > 0")
        if self.schedule not in ("cosine", "constant"):
            raise InputError("params key optimize.schedule: expected cosine or constant")
        if self.collision_weight < 0 or self.dense_max_step <= 0 or self.threads < 1:
            raise InputError(
                "params keys optimize.collision_weight >= 0, dense_max_step > 0, threads >= 1"
            )
        if self.device not in ("cpu", "cuda", "auto"):
            raise InputError("params key optimize.device: expected cpu, cuda or auto")
        for key in ("max_queries", "batch_paths"):
            value = getattr(self, key)
            if value is not None and value < 1:
                raise InputError(f"params key optimize.{key}: expected null or >= 1")


@dataclass(frozen=True)
class TimingParams:
    """The ``timing`` stage (paper Table 3): ours vs OMPL RRT / RRT-Connect, side by side."""

    queries_per_pair: int | None = None
    """Test queries per start-goal region pair (the first n in grid order); None = all 330."""
    trials: int = 3
    """Trials per method and query (paper: 3; RRT, RRT-Connect and CAG seeded per trial)."""
    timeout_s: float = 60.0
    """Cap per RRT / RRT-Connect query; beyond it a failure (paper: 60 s)."""
    cag_timeout_s: float = 60.0
    """Cap of the CAG repair of one path (all its stretches together); beyond it a failure."""
    steps: int = 200
    """Waypoints of the latent straight line (paper: 200)."""
    success_threshold: float = 0.05
    """Flange reconstruction error (m) for "Ours w/o CAG" to count start/goal reached (5 cm)."""
    dense_max_step: float = 0.01
    """Joint step (rad) of the dense path check (ours, CAG and the verification of OMPL paths)."""
    resolution: float = 0.01
    """OMPL motion check: largest joint step (rad) between checked postures, the dense-check
    rule (OMPL's default validator: 1 % of the extent in L2, 0.136 rad)."""
    range: float | None = None
    """RRT / RRT-Connect maximum edge length (rad); None = OMPL default (0.2 x extent = 2.72)."""
    simplify: bool = True
    """OMPL path simplification after RRT / RRT-Connect, inside the timed region (MoveIt does)."""
    shortcut_margin: int = 10
    """CAG shortcuts each repaired stretch plus this many generated waypoints either side."""
    seed: int = 0
    """Base OMPL seed; trial k of a query uses seed + k."""
    device: str = "cpu"
    """torch device of E and G: ``cpu``, ``cuda``, or ``auto`` (cuda when available)."""
    threads: int = 1
    """torch intra-op threads (the machine has 2 cores shared by everyone)."""
    candidates: int = 16
    """K candidate latent curves per query for "Ours" and the joint-space-curves baseline
    (Table 3 also shows "Ours w/o CAG" at K = 1, the paper's straight line)."""
    candidate_seed: int = 0
    """Seed of the candidates' Bézier control points."""
    rrt_trials: int | None = None
    """RRT runs on the first n trials of each query only (None: all ``trials``, the paper);
    RRT is the slowest row (~1 s mean here), so the stage fits its time with 1."""
    time_trials: int = 1
    """Trials per (query, method) whose path TOPP-RA times for Table 3's duration and peak jerk
    (outside the clocks; ~0.2 s each); 0 = none."""

    def validate(self) -> None:
        if self.candidates < 1:
            raise InputError(f"params key timing.candidates={self.candidates}: expected >= 1")
        if self.queries_per_pair is not None and self.queries_per_pair < 1:
            raise InputError("params key timing.queries_per_pair: expected null or >= 1")
        if self.time_trials < 0:
            raise InputError("params key timing.time_trials: expected >= 0")
        if self.rrt_trials is not None and self.rrt_trials < 1:
            raise InputError("params key timing.rrt_trials: expected null or >= 1")
        if self.trials < 1 or self.steps < 2 or self.threads < 1 or self.shortcut_margin < 0:
            raise InputError(
                "params keys timing.trials >= 1, steps >= 2, threads >= 1, shortcut_margin >= 0"
            )
        if not (self.timeout_s > 0 and self.cag_timeout_s > 0):
            raise InputError("params keys timing.timeout_s, timing.cag_timeout_s: expected > 0")
        if not (self.success_threshold > 0 and self.dense_max_step > 0 and self.resolution > 0):
            raise InputError(
                "params keys timing.success_threshold, dense_max_step, resolution: expected > 0"
            )
        if self.range is not None and not self.range > 0:
            raise InputError("params key timing.range: expected null or > 0")
        if self.device not in ("cpu", "cuda", "auto"):
            raise InputError("params key timing.device: expected cpu, cuda or auto")


def _check_type(section: str, name: str, value, annotation) -> object:
    """Coerce/validate one value against a (string) annotation; raise InputError on mismatch."""
    hint = annotation
    origin = typing.get_origin(hint)
    key = f"{section}.{name}"
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if hint in (int, float, str, bool):
        if isinstance(value, bool) and hint is not bool:
            raise InputError(f"params key {key}: expected {hint.__name__}, got {value!r}")
        if not isinstance(value, hint):
            raise InputError(f"params key {key}: expected {hint.__name__}, got {value!r}")
        return value
    if origin in (list, tuple):
        if not isinstance(value, list | tuple):
            raise InputError(f"params key {key}: expected a list, got {value!r}")
        (item,) = typing.get_args(hint)[:1]
        return tuple(_check_type(section, f"{name}[]", v, item) for v in value)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _check_type(section, name, value, arg)
            except InputError:
                pass
        raise InputError(f"params key {key}: {value!r} does not match {hint}")
    if origin is dict or hint is dict:
        if not isinstance(value, dict):
            raise InputError(f"params key {key}: expected a mapping, got {value!r}")
        return value
    return value


def from_mapping(cls, section: str, raw: dict):
    """Build dataclass ``cls`` from ``raw``, rejecting unknown keys and wrong types."""
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise InputError(f"params section {section!r}: expected a mapping, got {raw!r}")
    known = {f.name: f for f in fields(cls)}
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(raw) - set(known))
    if unknown:
        raise InputError(
            f"params section {section!r}: unknown key(s) {', '.join(unknown)}; "
            f"known keys are {', '.join(known)}"
        )
    values = {n: _check_type(section, n, v, hints[n]) for n, v in raw.items()}
    obj = cls(**values)
    validate = getattr(obj, "validate", None)
    if validate is not None:
        validate()
    return obj


def load_raw(path: str | Path = PARAMS_FILE) -> dict:
    """Parse ``params.yaml`` (or another file) into a dict, with a clear error when unreadable."""
    try:
        with open(path) as f:
            raw = yaml.safe_load(f) or {}
    except FileNotFoundError:
        raise InputError(f"{path}: no such params file") from None
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(raw, dict):
        raise InputError(f"{path}: expected a mapping of sections at the top level")
    return raw


def load_section(section: str, cls, path: str | Path = PARAMS_FILE):
    """Load one section of ``params.yaml`` as dataclass ``cls``."""
    raw = load_raw(path)
    if section not in raw:
        raise InputError(f"{path}: missing section {section!r}")
    return from_mapping(cls, section, raw[section])


def load_variants(path: str | Path = PARAMS_FILE) -> dict[str, dict]:
    """The ``variants`` section: extension variant name -> overrides of the ``train`` section,
    plus optionally ``model:`` overrides of the ``model`` section (each checked by building the
    params it gives); {} when the section is absent."""
    params = load_raw(path)
    raw = params.get("variants") or {}
    if not isinstance(raw, dict):
        raise InputError(f"params section 'variants': expected a mapping, got {raw!r}")
    base = params.get("train") or {}
    base_model = params.get("model") or {}
    for name, overrides in raw.items():
        if name in ("full", "no_map", "no_col") or not isinstance(overrides, dict):
            raise InputError(
                f"params key variants.{name}: expected a new variant name mapped to train overrides"
            )
        overrides = dict(overrides)
        model = overrides.pop("model", None) or {}
        if not isinstance(model, dict):
            raise InputError(
                f"params key variants.{name}.model: expected a mapping of model overrides, "
                f"got {model!r}"
            )
        from_mapping(TrainParams, f"variants.{name}", {**base, **overrides})
        from_mapping(ModelParams, f"variants.{name}.model", {**base_model, **model})
    return raw


def find_checkout(start: str | Path | None = None) -> Path | None:
    """The latentcgan checkout holding ``start`` (default: the working directory): the nearest
    folder at or above it with both ``params.yaml`` and ``dvc.yaml``; None outside one."""
    here = Path.cwd() if start is None else Path(start)
    for folder in (here.resolve(), *here.resolve().parents):
        if (folder / PARAMS_FILE).is_file() and (folder / "dvc.yaml").is_file():
            return folder
    return None


def planning_params(checkout: Path | None) -> tuple[PlanParams, TrajectoryParams]:
    """The ``plan`` and ``trajectory`` sections of the checkout's ``params.yaml``; outside a
    checkout the code's defaults (the paper's values, the same as the shipped params.yaml but
    ``plan.variant``: a checkpoint records its model and training params, not these)."""
    if checkout is None:
        return PlanParams(), TrajectoryParams()
    path = checkout / PARAMS_FILE
    return load_section("plan", PlanParams, path), load_section(
        "trajectory", TrajectoryParams, path
    )


def shipped_models() -> Path | None:
    """``models/`` of the checkout this package runs from (an editable install or
    ``PYTHONPATH=src``), where the shipped weights are; None for an installed wheel."""
    root = Path(__file__).resolve().parents[2]
    return root / "models" if (root / "dvc.yaml").is_file() and (root / "models").is_dir() else None


def default_model(checkout: Path | None, flag: str = "--model") -> Path:
    """``models/<plan.variant>`` of the checkout (the planning stages' variant); outside a
    checkout :class:`InputError`: one line naming ``flag`` and where the shipped weights are."""
    if checkout is not None:
        return checkout / "models" / planning_params(checkout)[0].variant
    models = shipped_models()
    if models is not None:
        variant = planning_params(models.parent)[0].variant
        where = f"the shipped weights are in {models / variant}"
    else:
        where = "the shipped weights are models/<variant>/ of a latentcgan checkout"
    raise InputError(
        f"no model: not in a latentcgan checkout here ({Path.cwd()}); pass {flag} "
        f"(a models/<variant> folder or its model.pt); {where}"
    )


def to_dict(obj) -> dict:
    """A params dataclass as a plain dict (tuples as lists), e.g. to store in a checkpoint."""

    def plain(v):
        if isinstance(v, tuple):
            return [plain(x) for x in v]
        return v

    return {k: plain(v) for k, v in dataclasses.asdict(obj).items()}


def merge(base: dict, overlay: dict, where: str = "") -> dict:
    """Deep-merge ``overlay`` into ``base``; an overlay key absent from ``base`` is an error."""
    out = dict(base)
    for key, value in overlay.items():
        name = f"{where}{key}"
        if key not in base:
            raise InputError(f"profile key {name}: not a key of params.yaml")
        if isinstance(value, dict) and isinstance(base[key], dict):
            out[key] = merge(base[key], value, f"{name}.")
        else:
            out[key] = value
    return out


def apply_profile(profile: str | Path, params: str | Path = PARAMS_FILE) -> None:
    """Merge a profile overlay into ``params.yaml`` (atomically)."""
    from latentcgan.files import write_text

    merged = merge(load_raw(params), load_raw(profile))
    write_text(params, yaml.safe_dump(merged, sort_keys=False))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m latentcgan.config",
        description="Apply a profile overlay (profiles/<name>.yaml) to params.yaml.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("apply", help="merge PROFILE into params.yaml")
    p.add_argument("profile", help="path of the overlay, e.g. profiles/tiny.yaml")
    p.add_argument("--params", default=PARAMS_FILE)
    args = parser.parse_args(argv)
    try:
        apply_profile(args.profile, args.params)
    except InputError as exc:
        raise SystemExit(f"error: {exc}") from None


if __name__ == "__main__":
    main()
