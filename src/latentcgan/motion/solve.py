"""Answer one planning query end to end: plan, repair (CAG), time-parameterise, verify.

``latentcgan plan`` and the ``export`` stage both call :func:`solve_query`; exporters then write
the verified trajectory (``export_mcap``, ``record_rerun``). Planners:

- ``latent``: the paper's planner. z_s = E(theta_s, c), z_g = E(theta_g, c), a straight latent
  line of ``steps`` waypoints, optionally optimised with Adam through G for an objective
  (``planning.plan_latent``); the generated joint path is joined to the exact start and goal and
  made collision-free by CAG (``repair.cag_repair``: RRT-Connect on the colliding stretches).
- ``rrtconnect``: OMPL RRT-Connect alone (``repair.plan_ompl``, simplified); needs no model.

The joint path is then timed by TOPP-RA under the UR5e limits and verified on its 500 Hz samples
(``trajectory.time_parameterise``). Everything here returns values; nothing is written.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from latentcgan.config import PlanParams, TrajectoryParams
from latentcgan.errors import InputError
from latentcgan.motion.trajectory import Trajectory, TrajectoryError, densify, time_parameterise
from latentcgan.planning.repair import started_over
from latentcgan.world.scene import Scene, validate_postures

PLANNERS = ("latent", "rrtconnect")
OBJECTIVES = ("none", "velocity", "acceleration", "jerk", "mix", "length")


class PlanningError(RuntimeError):
    """The planner found no collision-free path (OMPL timeout, CAG failure)."""


class MarginScene:
    """A scene whose ``collides`` also counts postures within ``margin`` (m) of the shelf, floor
    or pedestal (self distances are not included); everything else is the wrapped scene's.

    Used only to repair a timed curve that grazed an obstacle: bridges planned with it keep
    the margin, so the curve through them stays clear.
    """

    def __init__(self, scene: Scene, margin: float):
        self._scene = scene
        self.margin = margin

    def collides(self, theta) -> np.ndarray:
        r = self._scene.check(np.atleast_2d(np.asarray(theta, dtype=float)))
        return r.collision | (r.clearance < self.margin) | (r.env_clearance < self.margin)

    def __getattr__(self, name):
        return getattr(self._scene, name)


@dataclass(frozen=True)
class Solution:
    """A verified answer to one query and how it was found."""

    planner: str
    objective: str
    stages: list[str]
    joint_path: np.ndarray  # (W, 6) collision-free path handed to TOPP-RA, radians
    trajectory: Trajectory
    planning_s: float  # planner (+ optimisation) + CAG wall time
    timing_s: float  # TOPP-RA + verification wall time
    min_clearance: float  # over the samples, robot-shelf distance (m), saturated at 0.15
    cag_repaired: bool | None = None  # None: planner without CAG (rrtconnect)
    cag_stretches: int = 0
    plan_status: str = ""
    """The latent planner's ``PlanResult.status`` ("free", "repaired", "direct RRT-Connect
    after ..."); empty for rrtconnect."""
    latent_path: np.ndarray | None = None  # (T, 6) in [0, 1]^6 for the latent planner
    extra: dict[str, str] = field(default_factory=dict)
    clearance_margin: float = 0.0  # m, kept by every sample to shelf, floor and pedestal
    min_env_clearance: float = 0.15  # over the samples, robot-floor/pedestal distance (m)

    @property
    def restarted(self) -> bool:
        """Whether the latent planner's repair started over (``PlanResult.restarted``, read
        from ``plan_status``)."""
        return started_over(self.plan_status)

    def summary(self) -> str:
        """The few lines ``latentcgan plan`` prints."""
        t = self.trajectory
        if self.cag_repaired is None:
            cag = "not used (rrtconnect)" if self.planner == "rrtconnect" else "not needed"
        elif self.restarted:  # no repair: the planner started over
            colliding = (
                f"; the generated path had {self.cag_stretches} colliding stretch(es)"
                if self.cag_stretches
                else ""
            )
            cag = f"started over ({self.plan_status}{colliding})"
        elif self.cag_repaired:
            cag = f"repaired {self.cag_stretches} colliding stretch(es) with RRT-Connect"
        else:
            cag = "nothing to repair (generated path collision-free)"
        lines = [f"stages:          {' -> '.join(self.stages)}"]
        if "objective_cost" in self.extra:  # the criterion of the latent path (radians, T steps)
            before, after = (
                float(self.extra[k]) for k in ("objective_cost_before", "objective_cost")
            )
            change = f" ({after / before - 1:+.1%})" if before > 0 else ""
            lines.append(
                f"{self.objective + ':':<17}{before:.6g} -> {after:.6g}{change} "
                "(the generated path before and after the optimiser)"
            )
        lines += [
            f"CAG:             {cag}",
            f"duration:        {t.duration:.3f} s ({len(t.time)} samples at "
            f"{t.sample_rate_hz:g} Hz)",
            f"peak speed:      {t.peak_velocity_fraction:.3f} of "
            f"{t.velocity_limit.max():.4g} rad/s",
            f"peak accel:      {t.peak_acceleration_fraction:.3f} of "
            f"{t.acceleration_limit.max():.4g} rad/s^2",
            f"min clearance:   {self.min_clearance * 100:.1f} cm to the shelf, "
            f"{self.min_env_clearance * 100:.1f} cm to floor/pedestal (samples; margin "
            f"{self.clearance_margin * 100:g} cm)",
            f"planning time:   {self.planning_s * 1e3:.1f} ms (+ {self.timing_s * 1e3:.0f} ms "
            "TOPP-RA and checks)",
        ]
        return "\n".join(lines)


def check_query(scene: Scene, start, goal, clearance: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Validate start and goal (range, NaN, shape), that neither collides and that both keep
    ``clearance`` (m) to the shelf, floor and pedestal; radians (6,)."""
    start = validate_postures(start, "start")[0]
    goal = validate_postures(goal, "goal")[0]
    for what, q in (("start", start), ("goal", goal)):
        r = scene.check(q)
        if r.collision:
            kinds = [
                k
                for k, f in (
                    ("self", r.self_collision),
                    ("environment", r.env_collision),
                    ("shelf", r.shelf_collision),
                )
                if f
            ]
            c = scene.condition
            raise InputError(
                f"{what} posture collides ({', '.join(kinds)}) at condition "
                f"{c.x:g},{c.y:g},{c.h:g}; expected a collision-free posture"
            )
        nearest = min(float(r.clearance), float(r.env_clearance))
        if nearest < clearance:
            what_obstacle = "shelf" if r.clearance <= r.env_clearance else "floor/pedestal"
            c = scene.condition
            raise InputError(
                f"{what} posture is {nearest * 1e3:.1f} mm from the {what_obstacle} at condition "
                f"{c.x:g},{c.y:g},{c.h:g}; expected at least the clearance margin "
                f"{clearance * 1e3:g} mm"
            )
    return start, goal


def solve_query(
    scene: Scene,
    start,
    goal,
    planner: str = "latent",
    objective: str = "none",
    model=None,
    depth: np.ndarray | None = None,
    params: PlanParams | None = None,
    trajectory_params: TrajectoryParams | None = None,
    latent_planner=None,
) -> Solution:
    """Plan, repair and time one query at the scene's current condition.

    ``latent_planner`` (a :class:`motion.planner.Planner` set to the scene's condition) keeps
    the model's condition features between queries; without it one is made from ``model`` and
    ``depth``. Raises :class:`InputError` for bad input, :class:`PlanningError` when no
    collision-free path was found and ``trajectory.TrajectoryError`` when no verified timing
    exists.
    """
    params = params or PlanParams()
    trajectory_params = trajectory_params or TrajectoryParams()
    if planner not in PLANNERS:
        raise InputError(f"planner {planner!r}: expected one of {', '.join(PLANNERS)}")
    if objective not in OBJECTIVES:
        raise InputError(f"objective {objective!r}: expected one of {', '.join(OBJECTIVES)}")
    if planner == "rrtconnect" and objective != "none":
        raise InputError(f"objective {objective!r} needs --planner latent (RRT-Connect has none)")
    margin = trajectory_params.clearance
    start, goal = check_query(scene, start, goal, margin)
    from latentcgan.planning.repair import cag_repair, plan_ompl

    base_scene, scene = scene, scene.with_clearance(margin)  # planners keep the margin

    latent = None
    extra: dict[str, str] = {}
    if planner == "rrtconnect":
        result = plan_ompl(scene, start, goal, "rrtconnect", params.timeout_s, params.seed)
        if result.path is None:
            raise PlanningError(f"RRT-Connect found no path: {result.status}")
        path, planning_s = result.path, result.time_s
        stages = ["RRT-Connect (OMPL, simplified)"]
        cag_repaired, stretches, plan_status = None, 0, ""
    else:
        if latent_planner is None:
            if model is None or depth is None:
                raise InputError("the latent planner needs a model and the condition's depth image")
            from latentcgan.motion.planner import Planner

            latent_planner = Planner(model, params, scene)
            latent_planner.set_condition(depth=depth)
        else:
            latent_planner.scene = scene  # its checks and CAG keep the clearance margin
        plan = latent_planner.plan(start, goal, None if objective == "none" else objective)
        k = plan.candidates
        stages = ["E (start, goal)"]
        if k == 0:  # start and goal within one dense step: nothing planned (Planner._near)
            stages = [plan.status]
        elif k == 1:
            stages.append(f"latent line ({params.steps} waypoints)")
        else:
            which = "line" if plan.candidate == 0 else f"curve {plan.candidate}"
            stages.append(
                f"{k} latent curves ({params.steps} waypoints, batched through G), "
                + (f"{which} free" if plan.free_without_cag else f"none free, {which} to repair")
            )
        if objective != "none" and k:
            stages.append(
                f"L-BFGS on {objective} ({params.optimize_bases} bases, <= "
                f"{params.optimize_iterations} it., {_budget(params.optimize_budget_s)})"
                if params.optimize_form == "basis"
                else f"Adam on {objective} ({params.iterations} it., <= "
                f"{_budget(params.optimize_budget_s)})"
            )
        if k:
            stages.append("G")
        if plan.path is None:
            raise PlanningError(
                f"CAG could not make the generated path collision-free: {plan.status}"
            )
        if k:
            stages.append("CAG" + (" (repaired)" if plan.repaired else " (no repair needed)"))
        if plan.restarted and plan.detour != "restarted":
            stages[-1] = "CAG (" + plan.status + ")"
        if plan.seconds.get("shorten", 0.0) > 0:
            stages.append(f"shortened ({params.shorten}, {_budget(params.shorten_budget_s)})")
        if plan.detour == "restarted":
            stages.append(plan.status)
        elif plan.detour == "kept":
            stages.append(
                f"a detour raced against a direct RRT-Connect (<= {params.detour_budget_s:g} s): "
                "kept"
            )
        if plan.seconds.get("smooth", 0.0) > 0:
            stages.append(f"jerk-smoothed (joint space, weight {params.jerk_smoothing:g})")
        path, planning_s = plan.path, plan.planning_s
        cag_repaired, stretches, plan_status = plan.repaired, plan.stretches, plan.status
        if k == 0:  # nothing was generated, nothing repaired
            cag_repaired = None
        latent = plan.latent_path
        if plan.cost is not None:
            extra["objective_cost"] = f"{plan.cost:.6g}"
            extra["objective_cost_before"] = f"{plan.cost_before:.6g}"
    import toppra  # noqa: F401 - imported before the clock starts (~1 s on first use)

    # objective jerk: the jerk-limited timing (box filters on TOPP-RA's s(t), issue 22)
    filters = tuple(params.jerk_filter_s) if objective == "jerk" and planner == "latent" else ()
    t0 = time.perf_counter()
    for attempt in range(1 + params.retime_repairs):
        try:
            traj = time_parameterise(scene, path, trajectory_params, jerk_filter_s=filters)
            break
        except TrajectoryError as exc:
            if exc.samples is None or attempt == params.retime_repairs:
                raise
            # The timed curve touched an obstacle the path only grazes (OMPL-simplified paths
            # pass within millimetres, free at the 0.01 rad check): CAG with a safety margin
            # replaces every stretch of the (densified) path closer than the margin by a fresh
            # RRT-Connect bridge, and the result is re-timed.
            repair = cag_repair(
                MarginScene(base_scene, margin + params.retime_margin),
                densify(path, trajectory_params.knot_step),
                start,
                goal,
                params.timeout_s,
                params.seed + 1 + attempt,
            )
            if repair.path is None:
                raise PlanningError(f"re-timing repair failed: {repair.status}") from None
            path = repair.path
            stages.append("CAG on the timed curve")
            extra["retime_repairs"] = str(attempt + 1)
    timing_s = time.perf_counter() - t0
    stages.append(
        "TOPP-RA, jerk-limited (box filters "
        + " + ".join(f"{w:g}" for w in filters)
        + " s on s(t); verified samples)"
        if filters
        else "TOPP-RA (verified samples)"
    )
    checked = base_scene.check(traj.position)
    clearance = float(np.min(checked.clearance))
    return Solution(
        planner=planner,
        objective=objective,
        stages=stages,
        joint_path=path,
        trajectory=traj,
        planning_s=planning_s,
        timing_s=timing_s,
        min_clearance=clearance,
        cag_repaired=cag_repaired,
        cag_stretches=stretches,
        plan_status=plan_status,
        latent_path=latent,
        extra=extra,
        clearance_margin=margin,
        min_env_clearance=float(np.min(checked.env_clearance)),
    )


def _budget(seconds: float | None) -> str:
    """A plan budget for the stage line: ``<= 0.2 s`` or ``no clock`` (None)."""
    return "no clock" if seconds is None else f"<= {seconds:g} s"
