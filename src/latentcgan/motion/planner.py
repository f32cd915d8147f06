"""The latent planner as an object: load a model once, set a condition, plan many queries.

    planner = latentcgan.Planner.load("models/full")
    planner.set_condition(0.65, 0.0, 0.55)          # or set_condition(depth=image)
    result = planner.plan(start, goal)              # result.path, result.seconds, result.status

Per query (paper §Planning, batched): E once on the stacked start and goal, K candidate latent
curves (the straight line and K - 1 quadratic Bézier curves, ``latent.candidate_curves``); G
and the check in two rounds over the coarse waypoints (every 8th and the last): every 32nd
of all K curves (one G call, one check call), then the other coarse waypoints of those still
free (one G call, one check call); the survivors ranked under the query's objective on their
coarse waypoints (objective None: shortest in joint space), G on the full curves of the
first ``plan.dense_candidates`` of them (the best alone, then 4 per call) and
``repair.check_candidates`` (the remaining waypoints, then the dense check, each with an early
exit) until one is free: the best free one. K = 1 is the paper's planner exactly (G on the
line's T codes, then the check). The repair runs only when no candidate is free, from the one
with the fewest colliding waypoints seen, under ``plan.repair`` (``auto``: CAG within
``repair_budget_s`` and ``repair_max_stretches``, else a direct start -> goal RRT-Connect).
With an objective, the optimiser runs from the chosen candidate, then the repair. The
objectives of ``plan.shorten_objectives``: the final path is shortened (``plan.shorten``, within
``shorten_budget_s``); those of ``plan.smooth_objectives`` then smooth it in joint space
(``smoothing.smooth_jerk``, weight ``plan.jerk_smoothing``, densely verified): unshortened, the
jerk-optimised path was ~1.2 x longer and its executed RMS jerk 1.3 x that of objective None
(issue 22). Start and goal within one dense step: the straight joint segment.

The condition features of E and G (conv branch + FC_obs gates) are computed once in
:meth:`Planner.set_condition` and kept, with the scene, for every query at that condition;
index tensors are cached per batch shape, so a query does no set-up. ``model=None`` gives the
joint-space baseline: the same curves with G = E = identity (scaled joint space).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from latentcgan.config import PlanParams
from latentcgan.errors import InputError
from latentcgan.learning.models import FlowEncoder
from latentcgan.planning.flow_kernel import FlowKernel, flow_kernel
from latentcgan.planning.latent import (
    candidate_controls,
    candidate_curves,
    candidate_order,
    condition_gates,
    generate_paths,
    joint_array,
)
from latentcgan.planning.path_optimizer import optimize_paths
from latentcgan.planning.repair import (
    DEFAULT_RESOLUTION,
    cag_repair,
    check_candidates,
    direct_rrtconnect,
    flange_lengths,
    joint_length,
    segment_collisions,
    shorten_path,
    started_over,
)
from latentcgan.planning.smoothing import smooth_jerk
from latentcgan.world.scene import Condition, Scene, scale_joints, unscale_joints


@dataclass(frozen=True)
class Proposal:
    """The K candidates of one query and which one is collision-free (no CAG)."""

    path: np.ndarray | None
    """(T, 6) the generated joint path of ``start_index`` (rad), or None (``need_path=False``
    and no candidate free)."""
    ends: np.ndarray
    """(2, 6) the generated ends G(E(start)), G(E(goal)) (the same for every candidate)."""
    latent: torch.Tensor
    """(K, T, 6) the candidates' latent curves (candidate 0: the straight latent line)."""
    chosen: int | None
    """Best densely free candidate, or None."""
    start_index: int
    """The candidate CAG (or Adam) starts from: ``chosen``, else the fewest colliding."""
    order: np.ndarray
    """Candidates best first under the objective (K > 1: on their coarse waypoints)."""
    colliding: np.ndarray
    """(K,) colliding waypoints seen per candidate (coarse pass: all; fine: to the first)."""
    checks: int
    seconds: dict[str, float]
    """``encoder``, ``generator``, ``check`` wall times (s)."""

    @property
    def free(self) -> bool:
        return self.chosen is not None


@dataclass(frozen=True)
class PlanResult:
    """One query planned: the path, what it cost, and what was repaired."""

    path: np.ndarray | None
    """(W, 6) densely collision-free joint path from the exact start to the exact goal (rad), or
    None when CAG failed within the cap."""
    generated: np.ndarray
    """(T, 6) the generated path it started from (the chosen candidate, or Adam's result)."""
    latent_path: np.ndarray
    """(T, 6) that path's latent curve in [0, 1]^6 (scaled joints for the joint-space baseline)."""
    candidate: int
    """Index of the candidate used (0 = the straight line)."""
    candidates: int
    free_without_cag: bool
    """A candidate was collision-free as generated (CAG had nothing to repair in it)."""
    repaired: bool
    """CAG repaired colliding stretches (or the seams to the exact start and goal)."""
    stretches: int
    status: str
    """``free``, ``repaired``, CAG's fallback or its reason for failing."""
    checks: int
    seconds: dict[str, float] = field(default_factory=dict)
    """Wall times (s): ``encoder``, ``generator``, ``check``, ``optimize``, ``cag``, ``shorten``,
    ``restart`` (``plan.detour_restart``), ``smooth``, ``total``."""
    cost: float | None = None
    """The optimised path's objective cost (None without an objective)."""
    cost_before: float | None = None
    """The chosen candidate's objective cost before the optimisation (None without one)."""
    detour: str = ""
    """``plan.detour_restart``: ``""`` (off or not longer than the ratio), ``kept`` (the direct
    RRT-Connect found nothing shorter in time) or ``restarted`` (its path is ``path``; the
    status then says so; ``repaired`` and ``stretches`` stay those of the latent path)."""

    @property
    def solved(self) -> bool:
        return self.path is not None

    @property
    def restarted(self) -> bool:
        """The repair started over: ``path`` is a direct start -> goal RRT-Connect path."""
        return started_over(self.status)

    @property
    def planning_s(self) -> float:
        return self.seconds["total"]


class Planner:
    """Latent planning with condition features and the scene kept between queries."""

    def __init__(
        self,
        model=None,
        params: PlanParams | None = None,
        scene: Scene | None = None,
        dense_max_step: float = 0.01,
        cag_options: dict | None = None,
    ):
        self.model = model
        self.cag_options = dict(cag_options or {})
        """Extra keywords of ``repair.cag_repair`` (``resolution``, ``shortcut_margin``, ...)."""
        self.params = params or PlanParams()
        self.params.validate()
        self.scene = scene if scene is not None else Scene()
        self.dense_max_step = dense_max_step
        self.stride = 8  # coarse waypoints: every 8th (and the last), checked first
        self.survivor_batch = 4  # full curves generated per G call among coarse survivors
        self.first_batch = 1  # ... but the best ranked alone first (most often the one free)
        # round 2 (the other coarse waypoints of the round-1 survivors, one G call) off: it
        # seldom found a collision that the full check of the best one would not (issue 23)
        self.second_round = False
        self.depth: np.ndarray | None = None
        self.condition_s = 0.0  # wall time of the last set_condition's features
        self._gates: dict[str, list[torch.Tensor]] = {}
        self._index: dict[int, torch.Tensor] = {}
        self._controls: dict[int, np.ndarray] = {}
        self._pair = torch.zeros(2, dtype=torch.long)
        self._nets: dict[str, torch.nn.Module] = {}  # E and G with their weights frozen
        # the flow's E and G at the condition as plain tensor operations (flow_kernel), None:
        # zuko's own path (another model, or use_flow_kernel False)
        self.use_flow_kernel = True
        self._kernel: FlowKernel | None = None

    @classmethod
    def load(cls, path: str | Path | None = None, params: PlanParams | None = None) -> Planner:
        """A planner for ``models/<variant>`` (a folder holding model.pt) or a checkpoint; by
        default the planning variant (``plan.variant``) of the latentcgan checkout here.

        As ``latentcgan plan``: ``params`` default to the ``plan`` section of the checkout's
        ``params.yaml`` (outside a checkout the code's defaults), and the scene keeps its
        ``trajectory.clearance`` margin to shelf, floor and pedestal (``config.planning_params``).
        """
        from latentcgan.config import default_model, find_checkout, planning_params
        from latentcgan.learning.models import load_model

        checkout = find_checkout()
        plan, trajectory = planning_params(checkout)
        p = Path(path) if path is not None else default_model(checkout, "a path")
        p = p / "model.pt" if p.is_dir() or p.suffix != ".pt" else p
        if not p.is_file():
            raise InputError(f"model {str(path or p.parent)!r}: no checkpoint at {p}")
        return cls(load_model(p), params or plan, Scene().with_clearance(trajectory.clearance))

    # ------------------------------------------------------------------------------ condition
    def set_condition(
        self,
        x: float | Condition | None = None,
        y: float | None = None,
        h: float | None = None,
        depth: np.ndarray | None = None,
    ) -> None:
        """Move the scene's shelf to (x, y, h) metres (or a :class:`Condition`) and compute the
        networks' condition features from its depth image (or from ``depth`` (60, 80), the
        image a camera gave). ``depth`` alone keeps the scene's shelf where it is."""
        if isinstance(x, Condition):
            self.scene.set_condition(x.validate())
        elif x is not None:
            if y is None or h is None:
                raise InputError("set_condition: expected x, y and h (metres) or a Condition")
            self.scene.set_condition(Condition(float(x), float(y), float(h)).validate())
        elif depth is None:
            raise InputError("set_condition: expected a condition (x, y, h) or a depth image")
        image = self.scene.depth_image() if depth is None else np.asarray(depth, np.float32)
        if image.shape != (60, 80):
            raise InputError(f"depth image: expected shape (60, 80), got {image.shape}")
        self.depth = image
        t0 = time.perf_counter()
        self._gates = {}
        if self.model is not None:
            nets = {"encoder": self.model.encoder, "generator": self.model.generator}
            self._gates = {"generator": condition_gates(self.model.generator, image)}
            shared = isinstance(self.model.encoder, FlowEncoder)  # E = G^-1: G's features
            self._gates["encoder"] = (
                self._gates["generator"] if shared else condition_gates(self.model.encoder, image)
            )
            self._nets = {k: _frozen(net, self._nets.get(k)) for k, net in nets.items()}
            device = self._gates["generator"][0].device
            self._pair = torch.zeros(2, dtype=torch.long, device=device)
            self._index = {}  # index tensors live on the networks' device
            generator, gates = self._nets["generator"], self._gates["generator"]
            self._kernel = flow_kernel(generator, gates) if self.use_flow_kernel else None
        self.condition_s = time.perf_counter() - t0

    def _need_condition(self) -> None:
        if self.depth is None:
            raise InputError("no condition set: call planner.set_condition(x, y, h) first")

    def _index_of(self, n: int) -> torch.Tensor:
        if n not in self._index:
            device = self._gates["generator"][0].device
            self._index[n] = torch.zeros(n, dtype=torch.long, device=device)
        return self._index[n]

    def controls(self, k: int) -> np.ndarray:
        if k not in self._controls:
            self._controls[k] = candidate_controls(k, self.params.candidate_seed)
        return self._controls[k]

    # ------------------------------------------------------------------------------ queries
    def encode(self, start, goal) -> torch.Tensor:
        """(2, 6) latent codes of start and goal in one E call (scaled joints without a model)."""
        scaled = scale_joints(np.stack([start, goal]))
        if self.model is not None and self._kernel is not None and self._kernel.arrays:
            # E of two postures in NumPy, float64 (flow_kernel.FlowKernel.encode_array): at this
            # size a tensor operation's fixed cost is all of it (issue 23, session 15)
            z = self._kernel.encode_array(scaled)
            return torch.from_numpy(np.clip(z, 0.0, 1.0).astype(np.float32))
        x = torch.as_tensor(scaled, dtype=torch.float32)
        if self.model is None:
            return x.clamp(0.0, 1.0)
        gates = self._gates["encoder"]
        with torch.inference_mode():  # no autograd bookkeeping (E and G ~10 % faster here)
            x = x.to(gates[0].device)
            if self._kernel is not None:
                z = self._kernel.encode(x)
            else:
                z = self._nets["encoder"].forward_features(x, gates, self._pair)
            z = z.clamp(0.0, 1.0).cpu()
        return z.clone()  # a normal tensor again: Adam may start from curves built on it

    def generate(self, latent: torch.Tensor) -> np.ndarray:
        """(K, T, 6) joint paths (rad) of latent curves (K, T, 6), one G call for all codes."""
        if self.model is None:
            return unscale_joints(latent.double().clamp(0.0, 1.0).numpy())
        gates = self._gates["generator"]
        k = len(latent)
        net = self._nets["generator"] if self._kernel is None else self._kernel
        with torch.inference_mode():
            theta = generate_paths(net, latent.to(gates[0].device), gates, self._index_of(k))
            return joint_array(theta)

    def propose(
        self, start, goal, objective=None, candidates: int | None = None, need_path: bool = True
    ) -> Proposal:
        """The K candidates of a query and the best free one (no CAG, no Adam).

        K = 1: G on the line's T codes, then the check (the paper's planner). K > 1: G once on
        the coarse waypoints (every ``stride``-th and the last) of all K curves and those checked
        in one call; the candidates free there are ranked under the objective on their coarse
        waypoints, and G runs on the full curves of the first ``params.dense_candidates``
        survivors (the best alone, then ``survivor_batch`` per call, best first), until
        ``repair.check_candidates`` finds a densely free one (the best free one in the ranking
        among them). When none is free, the fewest-colliding of those generated in full is
        the one to repair (with no survivor: the fewest-colliding of all, generated then;
        skipped with ``need_path=False``: then ``path`` is None and only ``ends`` is known).
        """
        self._need_condition()
        k = self.params.candidates if candidates is None else int(candidates)
        t0 = time.perf_counter()
        z = self.encode(start, goal)
        t1 = time.perf_counter()
        latent = candidate_curves(z[0], z[1], self.controls(k), self.params.steps)
        t_gen = 0.0
        if k == 1:
            order = np.zeros(1, dtype=int)
            paths = self.generate(latent)
            t_gen = time.perf_counter() - t1
            check = check_candidates(self.scene, paths, order, self.dense_max_step, self.stride)
            chosen, colliding, checks = check.chosen, check.colliding, check.checks
            first, path, ends = 0, paths[0], paths[0, [0, -1]]
        else:
            t = latent.shape[1]
            coarse = np.unique(np.r_[np.arange(0, t, self.stride), t - 1])
            # round 1: every 4th coarse waypoint (and the last) of all K, one G call, one check
            head = np.zeros(len(coarse), dtype=bool)
            head[::4] = True
            head[-1] = True
            first = self.generate(latent[:, coarse[head]])  # (K, F, 6)
            t_gen += time.perf_counter() - t1
            hit = self.scene.collides(first.reshape(-1, 6))
            colliding, checks = hit.reshape(k, -1).sum(axis=1), hit.size
            ends = first[0, [0, -1]]
            alive = np.flatnonzero(colliding == 0)
            dead = [int(c) for c in candidate_order(first, objective) if colliding[c]]
            ranked_alive: list[int] = []
            if len(alive) and not self.second_round:  # ranked on round 1's waypoints alone
                ranked_alive = [int(alive[i]) for i in self._rank(first[alive], objective)]
            elif len(alive):  # round 2: the other coarse waypoints of those still free
                tg = time.perf_counter()
                second = self.generate(latent[alive][:, coarse[~head]])
                t_gen += time.perf_counter() - tg
                hit = self.scene.collides(second.reshape(-1, 6))
                colliding[alive] = hit.reshape(len(alive), -1).sum(axis=1)
                checks += hit.size
                coarse_paths = np.empty((len(alive), len(coarse), 6))
                coarse_paths[:, head], coarse_paths[:, ~head] = first[alive], second
                ranked_alive = [int(alive[i]) for i in self._rank(coarse_paths, objective)]
            order = np.array(ranked_alive + dead, dtype=int)
            survivors = [c for c in ranked_alive if colliding[c] == 0]
            survivors = survivors[: self.params.dense_candidates]  # the rest: seldom free
            chosen, path, made = None, None, {}
            cuts = [0, *range(self.first_batch, len(survivors), self.survivor_batch)]
            for lo, hi in zip(cuts, [*cuts[1:], len(survivors)], strict=True):
                batch = survivors[lo:hi]  # best ranked first
                tg = time.perf_counter()
                full = self.generate(latent[batch])  # one G call per batch of survivors
                t_gen += time.perf_counter() - tg
                check = check_candidates(
                    self.scene, full, None, self.dense_max_step, self.stride, coarse_done=True
                )
                checks += check.checks
                colliding[batch] += check.colliding
                made.update(zip(batch, full, strict=True))
                if check.chosen is not None:
                    chosen, path = batch[check.chosen], full[check.chosen]
                    break
            rank = np.empty(k, dtype=int)
            rank[order] = np.arange(k)
            # none free: the fewest colliding of those checked in full (else of all)
            pool = np.array(sorted(made) if made else range(k), dtype=int)
            best = pool[np.lexsort((rank[pool], colliding[pool]))[0]]
            first = chosen if chosen is not None else int(best)
            if path is None and first in made:
                path = made[first]
            if path is None and need_path:
                tg = time.perf_counter()
                path = self.generate(latent[first : first + 1])[0]
                t_gen += time.perf_counter() - tg
        t3 = time.perf_counter()
        return Proposal(
            path,
            ends,
            latent,
            chosen,
            first,
            order,
            colliding,
            checks,
            {"encoder": t1 - t0, "generator": t_gen, "check": t3 - t1 - t_gen},
        )

    def plan(
        self,
        start,
        goal,
        objective=None,
        candidates: int | None = None,
        seed: int | None = None,
        timeout_s: float | None = None,
    ) -> PlanResult:
        """Plan start -> goal (postures (6,) rad) at the current condition; see the module doc.

        ``objective``: None (the straight line / the shortest free candidate), a name of
        ``latent.OBJECTIVES`` or a user cost (``path_optimizer.optimize_paths`` with the params'
        ``optimize_*`` keys; ``result.cost_before`` / ``result.cost``); ``jerk`` also shortens
        and smooths the result (module doc). ``seed`` and
        ``timeout_s`` override the params' CAG seed and cap.
        """
        from latentcgan.world.scene import validate_postures

        start = validate_postures(start, "start")[0]
        goal = validate_postures(goal, "goal")[0]
        p = self.params
        seed = p.seed if seed is None else seed
        timeout_s = p.timeout_s if timeout_s is None else timeout_s
        t0 = time.perf_counter()
        if np.abs(goal - start).max() <= self.dense_max_step:
            self._need_condition()
            return self._near(start, goal, t0)
        prop = self.propose(start, goal, objective, candidates)
        seconds = dict(prop.seconds)
        k = prop.start_index
        generated, latent_path, cost = prop.path, prop.latent[k], None
        free = prop.free
        t1 = time.perf_counter()
        cost_before = None
        if objective is not None and self.model is not None:
            basis = p.optimize_form != "waypoints"  # L-BFGS; else the paper's Adam
            term = 0.0 if free else p.optimize_collision_weight  # none free: bend it out with D
            if term > 0 and "discriminator" not in self._gates:  # once per condition
                d = _frozen(self.model.discriminator, self._nets.get("discriminator"))
                self._nets["discriminator"] = d
                self._gates["discriminator"] = condition_gates(d, self.depth)

            def dense_free(paths):  # (1, T, 6) -> (1,): the dense check, early exit
                return np.array(
                    [self.scene.path_first_collision(paths[0], self.dense_max_step) is None]
                )

            opt = optimize_paths(
                self._nets["generator"],
                self._gates["generator"],
                self._index_of(1),
                latent_path[None],
                objective,
                form=p.optimize_form,
                bases=p.optimize_bases,
                method="lbfgs" if basis else "adam",
                iterations=p.optimize_iterations if basis else p.iterations,
                lr=1.0 if basis else 3e-4,
                budget_s=p.optimize_budget_s
                if isinstance(objective, str)
                else p.criterion_budget_s,
                verify=dense_free,  # a colliding result goes to the repair
                discriminator=self._nets.get("discriminator") if term > 0 else None,
                discriminator_gates=self._gates.get("discriminator") if term > 0 else None,
                collision_weight=term,
            )
            generated, latent_path = opt.joint_path[0], opt.latent_path[0]
            cost_before, cost = float(opt.cost_before[0]), float(opt.cost[0])
            free = bool(opt.free[0])
        seconds["optimize"] = time.perf_counter() - t1
        t2 = time.perf_counter()
        path, checks = None, prop.checks
        if free:  # densely free already: only the seams to the exact start and goal are new
            seams_free = True
            for a, b in ((start, generated[0]), (generated[-1], goal)):
                seam = np.stack([a, b])
                _, seg, spent = segment_collisions(self.scene, seam, self.dense_max_step)
                checks += spent
                seams_free = seams_free and not seg.any()
            if seams_free:  # what cag_repair returns for a free path, without its dense check
                path = _join_ends(start, generated, goal)
                status, repaired, stretches = "free", False, 0
        name = "none" if objective is None else objective if isinstance(objective, str) else ""
        shorten = p.shorten if name in p.shorten_objectives else "none"
        if path is None:
            cag = cag_repair(
                self.scene,
                generated,
                start,
                goal,
                timeout_s,
                seed,
                self.dense_max_step,
                **{**self._repair_options(shorten != "none"), **self.cag_options},
            )
            path, checks = cag.path, checks + cag.checks
            status, repaired, stretches = cag.status, cag.needed, cag.stretches
        seconds["cag"] = time.perf_counter() - t2
        t3 = time.perf_counter()
        simplified = started_over(status) and p.direct_simplify  # OMPL simplified it
        shortened = path is not None and shorten != "none" and (p.shorten_direct or not simplified)
        if shortened:
            short = shorten_path(
                self.scene, path, shorten, self.dense_max_step, p.shorten_budget_s, seed
            )
            path, checks = short.path, checks + short.checks
        seconds["shorten"] = time.perf_counter() - t3 if shortened else 0.0  # 0: not run
        t4 = time.perf_counter()
        detour = ""
        if path is not None and shorten != "none" and p.detour_restart > 0:
            if not started_over(status):  # a direct path is RRT-Connect's already
                path, status, detour, spent = self._detour_restart(start, goal, path, status, seed)
                checks += spent
        seconds["restart"] = time.perf_counter() - t4
        seconds["smooth"] = 0.0  # exactly 0 when not run (solve_query names the stage)
        if path is not None and name in p.smooth_objectives and p.jerk_smoothing > 0:
            smooth = smooth_jerk(self.scene, path, p.jerk_smoothing, max_step=self.dense_max_step)
            path, checks = smooth.path, checks + smooth.checks
            seconds["smooth"] = smooth.seconds
        seconds["total"] = time.perf_counter() - t0
        return PlanResult(
            path=path,
            generated=generated,
            latent_path=np.asarray(latent_path, dtype=float),
            candidate=k,
            candidates=len(prop.latent),
            free_without_cag=prop.free,
            repaired=repaired,
            stretches=stretches,
            status=status,
            checks=checks,
            seconds=seconds,
            cost=cost,
            cost_before=cost_before,
            detour=detour,
        )

    def _rank(self, paths: np.ndarray, objective) -> np.ndarray:
        """Candidates (K, W, 6) on their coarse waypoints, best first: ``candidate_order``, or
        with objective None and ``plan.candidate_rank: flange`` by the flange's path length
        along the waypoints (ties keep the lower index)."""
        if objective is None and self.params.candidate_rank == "flange":
            return np.argsort(flange_lengths(self.scene, paths), kind="stable")
        return candidate_order(paths, objective)

    def _detour_restart(self, start, goal, path, status, seed) -> tuple[np.ndarray, str, str, int]:
        """``plan.detour_restart``: a path longer than that times the straight joint distance
        is raced against a direct start -> goal RRT-Connect (seeded, simplified, capped at
        ``detour_budget_s``, densely verified); the shorter in joint space is kept. Returns
        (path, status, ``PlanResult.detour``, checks spent)."""
        p = self.params
        length, straight = joint_length(path), float(np.linalg.norm(goal - start))
        if not length > p.detour_restart * straight:
            return path, status, "", 0
        found, checks, _ = direct_rrtconnect(
            self.scene,
            start,
            goal,
            p.detour_budget_s,
            seed,
            self.dense_max_step,
            self.cag_options.get("resolution", DEFAULT_RESOLUTION),
            self.cag_options.get("range"),
        )
        if found is None:
            return path, status, "kept", checks
        other = joint_length(found)
        if not other < length:
            return path, status, "kept", checks
        ratio = length / max(straight, 1e-12)
        return (
            found,
            f"direct RRT-Connect after a detour ({status}: {length:.2f} rad, {ratio:.2f} x the "
            f"straight joint distance; RRT-Connect's {other:.2f} rad)",
            "restarted",
            checks,
        )

    def _repair_options(self, shortened: bool) -> dict:
        """``cag_repair`` keywords of the repair policy (``params.repair``); ``shortened``: the
        whole path is shortened afterwards, so CAG's window shortcut is skipped (the shortening
        does it, cheaper), and the direct path's OMPL simplification too unless
        ``params.direct_simplify`` (the default: our shortcut on RRT-Connect's raw path falls
        short of OMPL's simplification)."""
        p = self.params
        out = {"shortcut": not shortened, "direct_simplify": p.direct_simplify or not shortened}
        if p.repair == "auto":
            out.update(
                max_stretches=p.repair_max_stretches,
                max_span=p.repair_max_span,
                stretch_budget_s=p.repair_budget_s,
            )
        elif p.repair == "direct":
            out.update(max_stretches=0)
        return out

    def _near(self, start: np.ndarray, goal: np.ndarray, t0: float) -> PlanResult:
        """Start and goal within one dense step (``dense_max_step`` per joint): the straight
        joint segment (one posture when they are equal), only its ends checked (the segment
        between them is the dense check's own step), no candidates, no repair, no shortening.
        ``latent_path`` is E at the ends, computed after the clock stops."""
        same = np.array_equal(start, goal)
        ends = start[None] if same else np.stack([start, goal])
        hit = self.scene.collides(ends)
        if hit.any():
            path, status = None, ("start" if hit[0] else "goal") + " collides"
        elif same:
            path, status = ends.copy(), "start = goal"
        else:
            path, status = ends.copy(), "straight segment (start and goal within one dense step)"
        total = time.perf_counter() - t0
        latent = self.encode(start, goal)[: len(ends)].double().numpy()  # E(start), E(goal)
        return PlanResult(
            path=path,
            generated=ends.copy(),
            latent_path=latent,
            candidate=0,
            candidates=0,
            free_without_cag=path is not None,
            repaired=False,
            stretches=0,
            status=status,
            checks=len(ends),
            seconds={k: 0.0 for k in ("encoder", "generator", "check", "optimize", "cag")}
            | {"shorten": 0.0, "restart": 0.0, "smooth": 0.0, "total": total},
        )


def _frozen(net: torch.nn.Module, previous: torch.nn.Module | None) -> torch.nn.Module:
    """An eval copy of ``net`` whose spectral-normalised weights are plain tensors: the
    parametrisation (W / sigma, recomputed at every call) is evaluated once here, not per query.
    The same outputs; ``previous`` is reused while it was made from this ``net``'s weights."""
    import dataclasses

    from torch.nn.utils import parametrize

    version = tuple(int(t._version) for t in net.state_dict().values())
    if previous is not None and getattr(previous, "_source", None) == (id(net), version):
        return previous
    params = getattr(net, "params", None)
    if params is None or not any(parametrize.is_parametrized(m, "weight") for m in net.modules()):
        return net  # nothing spectral-normalised (e.g. the flow extension's G and E)
    plain = type(net)(dataclasses.replace(params, spectral_norm=False))
    state = {k: v for k, v in net.state_dict().items() if ".parametrizations." not in k}
    with torch.no_grad():
        for name, module in net.named_modules():
            if parametrize.is_parametrized(module, "weight"):
                state[f"{name}.weight"] = module.weight.detach().clone()
    plain.load_state_dict(state)
    device = next(net.parameters()).device
    plain = plain.to(device).eval().requires_grad_(False)
    plain._source = (id(net), version)
    return plain


def _join_ends(start: np.ndarray, path: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """The exact start and goal joined to a path's ends, as ``cag_repair`` joins them."""
    parts = [path]
    if not np.array_equal(path[0], start):
        parts.insert(0, start[None])
    if not np.array_equal(path[-1], goal):
        parts.append(goal[None])
    return np.concatenate(parts)
