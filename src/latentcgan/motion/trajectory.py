"""Time parameterisation (SPEC §5): a collision-free joint path -> a verified 500 Hz trajectory.

TOPP-RA (``toppra``) finds the time-optimal timing of a curve through the path's knots (the path
densified to ``knot_step``) under the UR5e's joint speed and acceleration limits: a cubic spline
(C2) first, a shape-preserving cubic (PCHIP, C1) when the spline fails the checks. Two things can
go wrong between the planner's checked polyline and what a controller would execute, and both
are checked on the *samples*:

- TOPP-RA enforces the limits only at its grid points; between them the spline's curvature
  changes, so a sample may exceed a limit slightly. The limits handed to TOPP-RA are then
  tightened by the measured excess and the timing recomputed.
- Fallbacks on a collision or range problem: spline -> PCHIP curve -> the curve sampled
  directly (``const_accel``: the C2 time spline may leave the curve between grid points) ->
  denser knots.
- Smoothness: the densified knots are first smoothed (``smooth_knots``, ``params.smoothing``)
  where the smoothed polyline keeps the clearance, and TOPP-RA's result is parametrised by a C2
  spline in time (``params.parametrizer``): a generated path's wiggles otherwise made the
  time-optimal accelerations switch sign many times a second (``smoothness`` measures it).
- Clearance: every check runs on ``scene.with_clearance(params.clearance)``, so a sample closer
  than the margin to the shelf, floor or pedestal counts as a collision.
- The curve leaves the polyline between knots: the spline rings at corners and may leave the
  joint ranges where a generated path touches them; PCHIP stays inside the box spanned by two
  neighbouring knots (no overshoot) but costs ~25 % more time. The sampled trajectory is
  re-checked densely for collisions and ranges; on a failure the spline is replaced by PCHIP,
  and a PCHIP curve that still collides gets denser knots (halving the spacing pulls it onto
  the polyline) and is re-timed.

- A collision where the path's own polyline is not free (checked finer, near the colliding
  samples: an OMPL path runs along the clearance margin and may dip into it by micrometres
  between the postures its 0.01 rad check passed) ends the refinements at once: no curve helps.
  The :class:`TrajectoryError` then carries the samples, as does one after ``max_refinements``
  when any attempt collided, so that ``solve_query`` repairs the path (CAG) and re-times it.

A trajectory that still fails after ``max_refinements`` attempts raises :class:`TrajectoryError`;
:func:`verify` is what exporters call before writing a file.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from latentcgan.config import TrajectoryParams
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER, Scene, validate_postures

# toppra logs every solver step at INFO/DEBUG; its failures surface as return values here.
logging.getLogger("toppra").setLevel(logging.WARNING)
#: ``trajectory.parametrizer`` -> toppra's parametrizer. ``spline``: a C2 cubic spline in time
#: through TOPP-RA's grid; ``const_accel`` (piecewise-constant path acceleration, the earlier
#: default) gives bang-bang joint accelerations, peak jerk ~4,000 rad/s^3. The limits are
#: re-checked on the samples either way.
PARAMETRIZERS = {"spline": "ParametrizeSpline", "const_accel": "ParametrizeConstAccel"}
#: A timed curve that collides is first checked against the path's own polyline near the
#: collision, every ``collision_step * GRAZE_STEP_FRACTION`` rad (finer than the 500 Hz samples,
#: at most ``velocity_limit / sample_rate_hz`` ~ 0.006 rad apart, which the sample check sees).
GRAZE_STEP_FRACTION = 0.1


class TrajectoryError(RuntimeError):
    """No verified trajectory exists for a path (infeasible, or the curve cannot be made free).

    ``samples`` holds the last timed curve's positions (T, 6) when it failed by colliding: the
    path itself passes within the dense check's resolution of an obstacle, and a caller may
    repair that stretch (CAG) and time the result again.
    """

    def __init__(self, message: str, samples: np.ndarray | None = None):
        super().__init__(message)
        self.samples = samples


@dataclass(frozen=True)
class Trajectory:
    """Joint positions, velocities and accelerations sampled at ``sample_rate_hz`` from t = 0."""

    time: np.ndarray  # (T,) seconds, exactly k / sample_rate_hz
    position: np.ndarray  # (T, 6) radians
    velocity: np.ndarray  # (T, 6) rad/s
    acceleration: np.ndarray  # (T, 6) rad/s^2
    knots: np.ndarray  # (K, 6) the curve's knots: the path, deduplicated and densified
    velocity_limit: np.ndarray  # (6,) rad/s
    acceleration_limit: np.ndarray  # (6,) rad/s^2
    sample_rate_hz: float
    refinements: int  # re-timings/densifications needed before the samples passed
    curve: str = "spline"  # "spline" (cubic, C2) or "pchip" (shape-preserving, C1)
    clearance_margin: float = 0.0  # m to shelf, floor and pedestal that every sample keeps
    parametrizer: str = "spline"  # key of PARAMETRIZERS, or "filtered" (jerk_filter_s)
    jerk_filter_s: tuple[float, ...] = ()  # box filter widths of a jerk-limited timing (s)

    @property
    def duration(self) -> float:
        return float(self.time[-1])

    @property
    def peak_velocity_fraction(self) -> float:
        """max_t,j |q̇_j(t)| / limit_j over the samples."""
        return float(np.max(np.abs(self.velocity) / self.velocity_limit))

    @property
    def peak_acceleration_fraction(self) -> float:
        """max_t,j |q̈_j(t)| / limit_j over the samples."""
        return float(np.max(np.abs(self.acceleration) / self.acceleration_limit))


def smoothness(traj: Trajectory, deadband: float = 0.01) -> dict[str, float]:
    """Jerk and acceleration chatter of a sampled trajectory.

    ``peak_jerk_rad_s3``: max over joints and samples of the finite-difference jerk
    |q̈(t + dt) - q̈(t)| / dt. ``accel_sign_changes_per_s``: per joint, the number of times the
    acceleration changes sign (values within ``deadband`` x the acceleration limit of zero are
    skipped, so rounding noise does not count), divided by the duration; the max over joints and
    the mean over joints (``..._mean``).
    """
    a = traj.acceleration
    if len(a) < 2:
        return {
            "peak_jerk_rad_s3": 0.0,
            "accel_sign_changes_per_s": 0.0,
            "accel_sign_changes_per_s_mean": 0.0,
        }
    jerk = np.abs(np.diff(a, axis=0)) * traj.sample_rate_hz
    changes = []
    for j in range(a.shape[1]):
        col = a[:, j]
        s = np.sign(col[np.abs(col) > deadband * traj.acceleration_limit[j]])
        changes.append(int(np.count_nonzero(s[1:] != s[:-1])))
    per_s = np.array(changes) / max(traj.duration, 1e-9)
    return {
        "peak_jerk_rad_s3": float(jerk.max()),
        "accel_sign_changes_per_s": float(per_s.max()),
        "accel_sign_changes_per_s_mean": float(per_s.mean()),
    }


def limits(params: TrajectoryParams) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint velocity and acceleration limits (6,), (6,) from the params."""
    return np.full(6, params.velocity_limit), np.full(6, params.acceleration_limit)


def deduplicate(path: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    """Drop waypoints that repeat the previous one (TOPP-RA needs a strictly increasing s).

    The exact last waypoint (the goal) is always kept.
    """
    path = np.atleast_2d(np.asarray(path, dtype=float))
    kept = [path[0]]
    for q in path[1:]:
        if np.abs(q - kept[-1]).max() > eps:
            kept.append(q)
    if len(kept) > 1:
        kept[-1] = path[-1]
    return np.array(kept)


def densify(path: np.ndarray, max_step: float) -> np.ndarray:
    """Subdivide each segment so that no joint moves more than ``max_step`` rad between knots."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(np.ceil(np.abs(b - a).max() / max_step)))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    return np.concatenate(out)


def smooth_knots(knots: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing of a knot sequence (K, 6) along its index, ``sigma`` in knots.

    The ends are padded by point reflection (2 q_0 - q_k), so the first and last knots stay
    exactly where they are and a straight stretch stays straight; the result is clipped to the
    joint ranges. ``sigma <= 0`` or fewer than 3 knots returns the knots unchanged.
    """
    knots = np.asarray(knots, dtype=float)
    if sigma <= 0 or len(knots) < 3:
        return knots
    from scipy.ndimage import gaussian_filter1d

    pad = min(len(knots) - 1, int(np.ceil(4 * sigma)))
    head = 2 * knots[0] - knots[pad:0:-1]
    tail = 2 * knots[-1] - knots[-2 : -pad - 2 : -1]
    padded = np.concatenate([head, knots, tail])
    out = gaussian_filter1d(padded, sigma, axis=0, mode="nearest", truncate=4.0)[pad:-pad]
    out = np.clip(out, JOINT_LOWER, JOINT_UPPER)
    out[0], out[-1] = knots[0], knots[-1]
    return out


class _PchipPath:
    """Shape-preserving piecewise cubic (PCHIP) through the knots, per joint, for TOPP-RA.

    Between two knots every joint stays between its two knot values: the curve never overshoots
    (a not-a-knot cubic spline rings at corners and left the joint ranges where a generated path
    touched them), so it stays inside the box spanned by neighbouring knots. C1; its second
    derivative jumps at knots, which the sample check and limit tightening absorb.
    """

    def __init__(self, s: np.ndarray, knots: np.ndarray):
        from scipy.interpolate import PchipInterpolator

        self._s = s
        self._knots = knots
        f = PchipInterpolator(s, knots, axis=0)
        self._f = (f, f.derivative(1), f.derivative(2))

    def __call__(self, path_positions, order: int = 0) -> np.ndarray:
        return self._f[order](path_positions)

    @property
    def dof(self) -> int:
        return self._knots.shape[1]

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([self._s[0], self._s[-1]])

    @property
    def waypoints(self):
        return self._s, self._knots

    def eval(self, ss):
        return self(ss, 0)

    def evald(self, ss):
        return self(ss, 1)

    def evaldd(self, ss):
        return self(ss, 2)


def _curve_and_grid(knots: np.ndarray, curve: str):
    """The interpolated curve through the knots (by arc length) and TOPP-RA's grid on it."""
    import toppra

    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(knots, axis=0), axis=1))])
    path = toppra.SplineInterpolator(s, knots) if curve == "spline" else _PchipPath(s, knots)
    # grid points: toppra's proposal refines where the spline bends; at least 2 per knot
    try:
        gridpoints = toppra.interpolator.propose_gridpoints(
            path, max_err_threshold=1e-4, max_seg_length=0.05, min_nb_points=2 * len(knots)
        )
    except ValueError:  # no convergence within toppra's 100 passes: a fine uniform grid
        gridpoints = np.linspace(s[0], s[-1], max(100, 8 * len(knots)))
    return path, gridpoints


def _instance(
    knots: np.ndarray,
    vlim: np.ndarray,
    alim: np.ndarray,
    curve: str,
    cache: dict | None,
    parametrizer: str | None = None,
):
    """TOPP-RA under the joint speed and acceleration limits on the ``curve`` through ``knots``
    (its curve and grid from ``cache`` when the knots and curve are the same; see
    :func:`_toppra`); ``parametrizer`` None: toppra's default."""
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    key = (curve, knots.shape, knots.tobytes())
    if cache is not None and cache.get("key") == key:
        path, gridpoints = cache["path"], cache["gridpoints"]
    else:
        path, gridpoints = _curve_and_grid(knots, curve)
        if cache is not None:
            cache.update(key=key, path=path, gridpoints=gridpoints)
    cons = [
        constraint.JointVelocityConstraint(np.stack([-vlim, vlim], axis=1)),
        constraint.JointAccelerationConstraint(np.stack([-alim, alim], axis=1)),
    ]
    extra = {} if parametrizer is None else {"parametrizer": parametrizer}
    return algo.TOPPRA(cons, path, gridpoints=gridpoints, **extra)


def _toppra(
    knots: np.ndarray,
    vlim: np.ndarray,
    alim: np.ndarray,
    rate: float,
    curve: str,
    parametrizer: str = "spline",
    cache: dict | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Time-optimal timing of the ``curve`` (``spline`` or ``pchip``) through ``knots``, sampled
    on the 1/rate grid.

    TOPP-RA's duration is stretched to the next multiple of 1/rate (a factor alpha >= 1, which
    only lowers speeds and accelerations) so that the last sample is exactly the goal. ``cache``
    keeps the curve and its grid between calls with the same knots and curve (re-timings under
    tightened limits).
    """
    instance = _instance(knots, vlim, alim, curve, cache, PARAMETRIZERS[parametrizer])
    timed = instance.compute_trajectory(0.0, 0.0)
    if timed is None:
        return None
    steps = max(1, int(np.ceil(timed.duration * rate - 1e-9)))
    alpha = steps / (rate * timed.duration)
    t = np.arange(steps + 1) / rate
    tau = np.minimum(t / alpha, timed.duration)
    q = timed(tau, 0)
    qd = timed(tau, 1) / alpha
    qdd = timed(tau, 2) / alpha**2
    return t, q, qd, qdd


def _filtered(
    knots: np.ndarray,
    vlim: np.ndarray,
    alim: np.ndarray,
    rate: float,
    curve: str,
    widths: tuple[float, ...],
    cache: dict | None = None,
    oversample: int = 8,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """A jerk-limited timing of the ``curve`` through ``knots``: TOPP-RA's time-optimal path
    velocities on its grid, s(t) between grid points at constant path acceleration, then s(t)
    through causal box filters of the ``widths`` (s) in turn, sampled on the 1/rate grid.

    Each box turns the path acceleration's jumps into ramps as long as its width (the FIR jerk
    limiter of CNC interpolators); s(t), its velocity and acceleration are filtered alike, and
    q, q', q'' are those of the curve itself at the filtered s, so the samples never leave the
    curve. The motion starts and ends at rest and lasts up to ``sum(widths)`` longer than the
    time-optimal one. Averaging may exceed a limit where the optimal profile dips briefly: the
    caller's sample check tightens the limits then, as for TOPP-RA's own timing.
    """
    instance = _instance(knots, vlim, alim, curve, cache)
    path = instance.path
    instance.compute_parameterization(0.0, 0.0)
    data = instance.problem_data
    if data.sd_vec is None or data.return_code.name != "Ok":
        return None
    s = np.asarray(data.gridpoints, dtype=float)
    sd = np.maximum(np.asarray(data.sd_vec, dtype=float), 0.0)  # path velocity per grid point
    ds = np.diff(s)
    dt = 2.0 * ds / np.maximum(sd[:-1] + sd[1:], 1e-12)
    t_grid = np.concatenate([[0.0], np.cumsum(dt)])
    sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * ds)  # constant on each grid interval
    h = 1.0 / (rate * oversample)
    steps = int(np.ceil((t_grid[-1] + sum(widths)) * rate - 1e-9))
    t = np.arange(steps * oversample + 1) * h
    i = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, len(ds) - 1)
    tau = np.clip(t - t_grid[i], 0.0, dt[i])
    done = t >= t_grid[-1]
    pos = np.where(done, s[-1], s[i] + sd[i] * tau + 0.5 * sdd[i] * tau**2)
    vel = np.where(done, 0.0, sd[i] + sdd[i] * tau)
    acc = np.where(done, 0.0, sdd[i])
    for width in widths:  # causal: the output at t averages the input over [t - width, t]
        k = max(1, int(round(width / h)))
        box = np.full(k, 1.0 / k)
        rest = np.zeros(k - 1)  # before t = 0 the arm stands at s[0]
        pos = np.convolve(np.r_[rest + s[0], pos], box, "valid")
        vel = np.convolve(np.r_[rest, vel], box, "valid")
        acc = np.convolve(np.r_[rest, acc], box, "valid")
    pos = np.clip(pos[::oversample], s[0], s[-1])
    vel, acc = vel[::oversample, None], acc[::oversample, None]
    d1 = path(pos, 1)
    q = path(pos, 0)
    qd = d1 * vel
    qdd = path(pos, 2) * vel**2 + d1 * acc
    return np.arange(len(pos)) / rate, q, qd, qdd


def verify(
    scene: Scene,
    traj: Trajectory,
    start: np.ndarray,
    goal: np.ndarray,
    params,
    check_collisions: bool = True,
) -> list[str]:
    """Problems of a sampled trajectory (empty when it may be exported).

    Checks the samples: speeds and accelerations within the limits times
    ``1 + params.limit_tolerance``, positions within the joint ranges, start and goal exact with
    zero velocity, a uniform time grid, and no collision on the sampled polyline checked every
    ``params.collision_step`` rad (``Scene.path_first_collision``), where a posture closer than
    ``params.clearance`` to the shelf, floor or pedestal counts as a collision
    (``Scene.with_clearance``): every sample keeps the margin. ``check_collisions=False``
    skips that (most expensive) check.
    """
    problems = []
    tol = 1.0 + params.limit_tolerance
    dt = np.diff(traj.time)
    if len(dt) and np.abs(dt - 1.0 / traj.sample_rate_hz).max() > 1e-9:
        problems.append("samples are not on a uniform time grid")
    if not np.all(np.isfinite(traj.position)):
        problems.append("non-finite sample")
        return problems
    v = np.abs(traj.velocity).max(axis=0) / traj.velocity_limit
    a = np.abs(traj.acceleration).max(axis=0) / traj.acceleration_limit
    if v.max() > tol:
        problems.append(f"joint {int(v.argmax()) + 1} speed at {v.max():.4f} x the limit")
    if a.max() > tol:
        problems.append(f"joint {int(a.argmax()) + 1} acceleration at {a.max():.4f} x the limit")
    if (traj.position < JOINT_LOWER - 1e-9).any() or (traj.position > JOINT_UPPER + 1e-9).any():
        problems.append("a sample leaves the joint ranges")
    if not np.array_equal(traj.position[0], start) or not np.array_equal(traj.position[-1], goal):
        problems.append("first/last sample differ from start/goal")
    if np.abs(traj.velocity[[0, -1]]).max() > 1e-9:
        problems.append("non-zero velocity at start or goal")
    if not check_collisions:
        return problems
    k = _first_collision(scene, traj, params)
    if k is not None:
        problems.append(_collision_problem(traj, k, params))
    return problems


def _first_collision(scene: Scene, traj: Trajectory, params) -> int | None:
    """:func:`verify`'s collision check: the first sample interval that collides on the
    clearance view (closer than the margin to shelf, floor or pedestal), else None."""
    margin = getattr(params, "clearance", 0.0)
    return scene.with_clearance(margin).path_first_collision(traj.position, params.collision_step)


def _collision_problem(traj: Trajectory, k: int, params) -> str:
    margin = getattr(params, "clearance", 0.0)
    within = f" (or within the {margin * 1e3:g} mm clearance margin)" if margin > 0 else ""
    return f"collision{within} near t = {traj.time[k]:.3f} s"


def _path_grazes(scene: Scene, path: np.ndarray, near: np.ndarray, radius: float, step: float):
    """Whether the path's own polyline, checked every ``step`` rad, collides within ``radius``
    (max joint difference) of any posture in ``near`` (N, 6): a graze between the postures the
    planner's coarser check passed, which no curve through the path's knots can avoid."""
    fine = densify(path, step)
    close = np.zeros(len(fine), dtype=bool)
    for q in near:
        close |= np.abs(fine - q).max(axis=1) <= radius
    return bool(close.any() and scene.collides(fine[close]).any())


def _smoothed_knots(scene: Scene, path: np.ndarray, knot_step: float, params) -> np.ndarray:
    """The path densified to ``knot_step`` and smoothed (``smooth_knots``, sigma
    ``params.smoothing`` knots, then half of it) where the smoothed polyline stays free with the
    clearance margin; the plain densified path otherwise."""
    knots = densify(path, knot_step)
    sigma = getattr(params, "smoothing", 0.0)
    for s in (sigma, sigma / 2):
        if s <= 0:
            break
        candidate = smooth_knots(knots, s)
        if scene.path_first_collision(candidate, params.collision_step) is None:
            return candidate
    return knots


def time_parameterise(
    scene: Scene,
    path: np.ndarray,
    params: TrajectoryParams,
    jerk_filter_s: tuple[float, ...] = (),
) -> Trajectory:
    """TOPP-RA timing of a joint path (T, 6) radians, verified on its 500 Hz samples.

    The path must be collision-free as a polyline, keeping ``params.clearance`` (checked
    densely first). ``jerk_filter_s``: the jerk-limited timing (:func:`_filtered`, box filters
    of these widths on TOPP-RA's s(t); objective ``jerk``) instead of ``params.parametrizer``'s.
    Raises :class:`TrajectoryError` when no timing passes :func:`verify` within
    ``max_refinements``.
    """
    path = deduplicate(validate_postures(path, "path"))
    scene = scene.with_clearance(params.clearance)
    start, goal = path[0].copy(), path[-1].copy()
    vlim, alim = limits(params)
    rate = params.sample_rate_hz
    k = scene.path_first_collision(path, params.collision_step)
    if k is not None:
        raise TrajectoryError(f"the joint path collides between waypoints {k} and {k + 1}")
    if len(path) == 1:  # start == goal: a single sample
        z = np.zeros((1, 6))
        return Trajectory(
            np.zeros(1), path, z, z.copy(), path, vlim, alim, rate, 0, "spline", params.clearance
        )

    knot_step = params.knot_step
    knots = _smoothed_knots(scene, path, knot_step, params)
    scale_v, scale_a = 1.0, 1.0
    curve = "spline"
    parametrizer = params.parametrizer
    cache: dict = {}
    problems: list[str] = []
    collided = None  # the samples of the last attempt that collided
    for attempt in range(params.max_refinements + 1):
        if jerk_filter_s:
            timed = _filtered(knots, vlim * scale_v, alim * scale_a, rate, curve,
                              tuple(jerk_filter_s), cache)  # fmt: skip
        else:
            timed = _toppra(knots, vlim * scale_v, alim * scale_a, rate, curve, parametrizer, cache)
        if timed is None:
            raise TrajectoryError("TOPP-RA found no feasible timing for the path")
        t, q, qd, qdd = timed
        # the spline interpolates its end knots to rounding error; make them exact
        for end, value in ((0, start), (-1, goal)):
            if np.abs(q[end] - value).max() > 1e-7:
                raise TrajectoryError("the spline does not end at the path's start/goal")
            q[end] = value
            qd[end] = 0.0
        traj = Trajectory(
            t,
            q,
            qd,
            qdd,
            knots,
            vlim,
            alim,
            rate,
            attempt,
            curve,
            params.clearance,
            "filtered" if jerk_filter_s else parametrizer,
            tuple(jerk_filter_s),
        )
        # the collision check (most of the cost) only once the limits and ranges hold
        problems = verify(scene, traj, start, goal, params, check_collisions=False)
        if not problems:
            hit = _first_collision(scene, traj, params)
            if hit is None:
                return traj
            problems = [_collision_problem(traj, hit, params)]
            collided = traj.position
            near = q[hit : hit + 2]  # the colliding posture lies between these two samples
            step = params.collision_step * GRAZE_STEP_FRACTION
            if _path_grazes(scene, path, near, params.knot_step, step):
                # the polyline itself is not free there (an OMPL path runs along the margin and
                # dips into it between its 0.01 rad checks): no curve, parametrizer or knot
                # spacing can help, only a repair of the path (solve_query's CAG on the samples)
                raise TrajectoryError(
                    f"{problems[0]}, where the joint path itself is not free between the "
                    f"postures its {params.collision_step:g} rad check passed",
                    samples=collided,
                )
        # tighten the limits by the measured excess (limits hold only at TOPP-RA's grid points)
        v_ratio = np.max(np.abs(qd) / vlim)
        a_ratio = np.max(np.abs(qdd) / alim)
        tol = 1.0 + params.limit_tolerance
        if v_ratio > tol:
            scale_v *= 0.999 / v_ratio
        if a_ratio > tol:
            scale_a *= 0.999 / a_ratio
        if any(p.startswith(("collision", "a sample leaves")) for p in problems):
            if curve == "spline":
                # the C2 spline rings at corners; PCHIP stays between neighbouring knots
                curve, scale_v, scale_a = "pchip", 1.0, 1.0
            elif parametrizer != "const_accel" and not jerk_filter_s:
                # ParametrizeSpline re-interpolates q(t) between TOPP-RA's grid points and may
                # leave the curve (and the ranges); const_accel samples the curve itself
                parametrizer, scale_v, scale_a = "const_accel", 1.0, 1.0
            else:
                knot_step /= 2.0  # pull the curve onto the (free) polyline
                knots = densify(path, knot_step)
    # An attempt that collided flags the error as a collision even when the last one failed a
    # limit (the fallbacks reset the limits, so the budget may end while they are re-tightened):
    # the caller may repair the path then.
    last_collided = any(p.startswith("collision") for p in problems)
    earlier = "; an earlier attempt collided" if collided is not None and not last_collided else ""
    raise TrajectoryError(
        f"no verified trajectory after {params.max_refinements} refinements: "
        f"{'; '.join(problems)}{earlier}",
        samples=collided,
    )
