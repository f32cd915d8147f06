"""Sampling-based planning with OMPL: the RRT / RRT-Connect baselines and CAG (SPEC §4).

:func:`plan_ompl` plans in joint space with the scene's own collision checker
(:meth:`Scene.collides`) over the joint ranges of SPEC §1. Motions between states are checked by
our own OMPL motion validator with the rule of :meth:`Scene.path_is_free`: postures
a + (k/n)(b - a), k = 1..n, n = ceil(max_i |b_i - a_i| / resolution), so no joint moves more
than ``resolution`` (0.01 rad) between checked postures. The same samples as the dense check of
every path here, so an OMPL path (and every shortcut OMPL takes) is collision-free by exactly
our definition. (OMPL's default validator steps 1 % of the space's extent in L2, 0.136 rad here,
enough for a forearm to sweep ~10 cm between checks, through a 2 cm shelf panel; at an L2 step
of 0.01 rad its samples still fell between ours and 2 of 144 RRT paths failed our re-check.)

:func:`cag_repair` is the paper's collision avoidance guarantee: check a generated path
densely, replace each colliding stretch, between the free postures before and after it, by an
RRT-Connect path, shortcut, and verify the joined path densely.
"""

from __future__ import annotations

import builtins
import time
from dataclasses import dataclass

import numpy as np

from latentcgan.errors import InputError
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER, Scene, validate_postures


def started_over(status: str) -> bool:
    """Whether a latent plan's status (``PlanResult.status``, ``Solution.plan_status``) says the
    repair gave up on the generated path and planned start -> goal with RRT-Connect
    (``cag_repair``'s ``direct RRT-Connect after ...``; a failure reads
    ``...; direct <OMPL status>`` and has no path)."""
    return status.startswith("direct")


PLANNERS = ("rrtconnect", "rrt")
#: Largest joint step (rad) between postures checked along a motion (= the dense path check).
DEFAULT_RESOLUTION = 0.01
#: Postures per collision call along a motion (coarse samples first, then the rest: an early
#: exit finds most collisions after one call).
_CHUNK = 16
_JOINTS = (0, 1, 2, 3, 4, 5)  # loop indices (``range`` is a parameter name below)


@dataclass(frozen=True)
class OmplResult:
    """Outcome of one OMPL query."""

    path: np.ndarray | None
    """(T, 6) joint path in radians from start to goal, or None when no exact solution."""
    time_s: float
    """Wall time of setup + solve + simplification (what a caller waits for), seconds."""
    solve_s: float
    """Wall time of OMPL's ``solve`` alone (no setup, no simplification), seconds."""
    checks: int
    """Validity checks (single postures) the planner asked for, simplification included."""
    planner: str
    """``rrtconnect`` or ``rrt``."""
    status: str
    """OMPL's planner status text (``Exact solution``, ``Timeout``, ...) or our own reason."""

    @property
    def solved(self) -> bool:
        return self.path is not None


def _ompl():
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    if ou.getLogLevel() in (ou.LogLevel.LOG_DEBUG, ou.LogLevel.LOG_INFO):
        ou.setLogLevel(ou.LogLevel.LOG_WARN)  # one INFO line per solve would drown the logs
    return ob, og, ou


def warm_up_ompl() -> None:
    """Import OMPL's modules now (~0.1-1 s on first use) so that no planner's clock pays it."""
    _ompl()


def _seed(ou, seed: int) -> None:
    """Reseed OMPL's seed generator (planners and samplers made after this are repeatable).

    OMPL logs an error when the seed changes after its first use, yet it does reseed: the same
    seed gives the same tree (probed: identical validity-check counts), so the message is muted.
    """
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed) + 1)  # OMPL treats 0 as "no seed"
    finally:
        ou.setLogLevel(level)


class _Checker:
    """Counted state and motion checks for OMPL with the scene's collision checker."""

    def __init__(self, scene: Scene, resolution: float):
        self.scene = scene
        self.resolution = resolution
        self.checks = 0
        self._q = np.empty(6)

    def valid(self, state) -> bool:
        self.checks += 1
        q = self._q
        for i in _JOINTS:
            q[i] = state[i]
        return not self.scene.collides(q)[0]

    def motion_free(self, a: np.ndarray, b: np.ndarray, coarse_only: bool = False) -> bool:
        """True when every posture a + (k/n)(b - a), k = 1..n, is free (a itself assumed free).

        The coarse postures (every ``_CHUNK``-th and the last) are checked first, so a colliding
        motion usually exits early; ``coarse_only``: only those (a cheap necessary condition,
        ~1/16 of the dense check's cost on a free motion; not a verification)."""
        delta = b - a
        n = max(1, int(np.ceil(np.abs(delta).max() / self.resolution)))
        t = np.arange(1, n + 1) / n
        coarse = np.zeros(n, dtype=bool)
        coarse[_CHUNK - 1 :: _CHUNK] = True
        coarse[-1] = True
        order = np.concatenate([t[coarse], t[~coarse]])
        if coarse_only:
            order = t[coarse]
            n = len(order)
        for c in builtins.range(0, n, _CHUNK):
            postures = a + order[c : c + _CHUNK, None] * delta
            self.checks += len(postures)
            if self.scene.collides(postures).any():
                return False
        return True

    def space_information(self, ob, setup=None, lower=JOINT_LOWER, upper=JOINT_UPPER):
        """(space, info, validator) with our validity checker and motion validator installed.

        The validator object is returned so the caller keeps it alive while OMPL uses it.
        """
        space = ob.RealVectorStateSpace(6)
        bounds = ob.RealVectorBounds(6)
        for i in _JOINTS:
            bounds.setLow(i, float(lower[i]))
            bounds.setHigh(i, float(upper[i]))
        space.setBounds(bounds)
        if setup is not None:
            space, info = setup(space)
        else:
            info = ob.SpaceInformation(space)
        info.setStateValidityChecker(self.valid)
        checker = self

        class DenseMotionValidator(ob.MotionValidator):
            def checkMotion(self, s1, s2, *last_valid):
                if last_valid:  # the (s1, s2, lastValid) overload: not used by RRT/RRT-Connect
                    raise NotImplementedError("DenseMotionValidator: lastValid overload")
                a = np.array([s1[i] for i in _JOINTS])
                b = np.array([s2[i] for i in _JOINTS])
                return checker.motion_free(a, b)

        validator = DenseMotionValidator(info)
        info.setMotionValidator(validator)
        return space, info, validator


def plan_ompl(
    scene: Scene,
    start: np.ndarray,
    goal: np.ndarray,
    planner: str = "rrtconnect",
    timeout_s: float = 60.0,
    seed: int = 0,
    range: float | None = None,  # noqa: A002 - OMPL's name for the maximum edge length
    resolution: float = DEFAULT_RESOLUTION,
    simplify: bool = True,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
) -> OmplResult:
    """Plan from ``start`` to ``goal`` (radians, (6,)) with OMPL in the scene's current condition.

    ``planner``: ``rrtconnect`` or ``rrt`` with OMPL's default parameters except ``range``
    (None: OMPL's default, 0.2 x the space's extent = 2.72 rad here) and the motion check
    (``resolution``: largest joint step in radians between checked postures, module docstring).
    ``simplify`` runs OMPL's default path simplification (MoveIt's default), inside the clock.
    ``lower``/``upper`` narrow the sampled joint box (CAG uses the full ranges). Seeded: the same
    seed gives the same path. An unsolved query (timeout, invalid start/goal) returns
    ``path=None`` with the reason in ``status``.
    """
    if planner not in PLANNERS:
        raise InputError(f"planner {planner!r}: expected one of {', '.join(PLANNERS)}")
    if not (np.isfinite(timeout_s) and timeout_s > 0):
        raise InputError(f"timeout_s={timeout_s!r}: expected a positive number of seconds")
    if not resolution > 0:
        raise InputError(f"resolution={resolution!r}: expected a positive step in radians")
    start = validate_postures(start, "start")[0]
    goal = validate_postures(goal, "goal")[0]
    ob, og, ou = _ompl()
    lower = JOINT_LOWER if lower is None else np.asarray(lower, dtype=float)
    upper = JOINT_UPPER if upper is None else np.asarray(upper, dtype=float)

    t0 = time.perf_counter()
    checker = _Checker(scene, resolution)
    collides = scene.collides
    if collides(start)[0] or collides(goal)[0]:
        which = "start" if collides(start)[0] else "goal"
        elapsed = time.perf_counter() - t0
        return OmplResult(None, elapsed, 0.0, 2, planner, f"{which} collides")

    _seed(ou, seed)
    holder = {}

    def make_setup(space):
        holder["setup"] = og.SimpleSetup(space)
        return space, holder["setup"].getSpaceInformation()

    space, info, _validator = checker.space_information(ob, make_setup, lower, upper)
    setup = holder["setup"]
    s, g = space.allocState(), space.allocState()
    for i in _JOINTS:
        s[i] = float(start[i])
        g[i] = float(goal[i])
    setup.setStartAndGoalStates(s, g)
    algo = og.RRTConnect(info) if planner == "rrtconnect" else og.RRT(info)
    if range is not None:
        algo.setRange(float(range))
    setup.setPlanner(algo)
    t_solve = time.perf_counter()
    status = setup.solve(float(timeout_s))
    solve_s = time.perf_counter() - t_solve
    path = None
    if setup.haveExactSolutionPath():
        if simplify:
            setup.simplifySolution()
        solution = setup.getSolutionPath()
        path = np.array(
            [
                [solution.getState(k)[i] for i in _JOINTS]
                for k in builtins.range(solution.getStateCount())
            ]
        )
        path[0], path[-1] = start, goal  # exact ends (OMPL copies them; guard against drift)
    elapsed = time.perf_counter() - t0
    return OmplResult(path, elapsed, solve_s, checker.checks, planner, str(status))


# ----------------------------------------------------------------------------------- CAG
def _segment_steps(delta: np.ndarray, max_step: float) -> np.ndarray:
    """Postures the dense check samples on each segment (T-1, 6) of a path: n = ceil(max_i
    |b_i - a_i| / max_step), at least 1; the segment's last one is its end waypoint."""
    return np.maximum(1, np.ceil(np.abs(delta).max(axis=1) / max_step).astype(int))


def segment_collisions(
    scene: Scene, path: np.ndarray, max_step: float = 0.01
) -> tuple[np.ndarray, np.ndarray, int]:
    """Dense check of every segment of a joint path (T, 6) in one pass.

    Returns ``(waypoint_collides (T,), segment_collides (T-1,), checks)``: segment k collides when
    any posture on [path[k], path[k+1]] does, sampled so that no joint moves more than
    ``max_step`` rad between checked postures (the rule of :meth:`Scene.path_is_free`).
    """
    path = np.atleast_2d(np.asarray(path, dtype=float))
    delta = np.diff(path, axis=0)  # (T-1, 6)
    steps = _segment_steps(delta, max_step)
    seg = np.repeat(np.arange(len(delta)), steps)  # segment of each interpolated posture
    offset = np.concatenate([[0], np.cumsum(steps)[:-1]])
    frac = (np.arange(len(seg)) - np.repeat(offset, steps) + 1) / np.repeat(steps, steps)
    inner = path[seg] + frac[:, None] * delta[seg]  # (N, 6), t in (0, 1], ends at path[k+1]
    hit = scene.collides(np.concatenate([path[:1], inner]))
    waypoint = np.empty(len(path), dtype=bool)
    waypoint[0] = hit[0]
    ends = np.cumsum(steps)  # index in ``inner`` + 1 of each segment's end posture
    waypoint[1:] = hit[ends]
    segment = np.zeros(len(delta), dtype=bool)
    np.logical_or.at(segment, seg, hit[1:])
    segment |= waypoint[:-1]
    return waypoint, segment, len(hit)


def dense_postures(path: np.ndarray, max_step: float = 0.01) -> np.ndarray:
    """The postures the dense check samples along a joint path (T, 6): its first waypoint and,
    per segment, a + (k/n)(b - a), k = 1..n, n = ceil(max_i |b_i - a_i| / max_step)."""
    path = np.atleast_2d(np.asarray(path, dtype=float))
    delta = np.diff(path, axis=0)
    steps = _segment_steps(delta, max_step)
    seg = np.repeat(np.arange(len(delta)), steps)
    offset = np.concatenate([[0], np.cumsum(steps)[:-1]])
    frac = (np.arange(len(seg)) - np.repeat(offset, steps) + 1) / np.repeat(steps, steps)
    return np.concatenate([path[:1], path[seg] + frac[:, None] * delta[seg]])


def flange_lengths(scene: Scene, paths: np.ndarray) -> np.ndarray:
    """Flange path lengths (m) of joint paths (K, T, 6) along their waypoints: the chords
    between the vertices' flange positions."""
    paths = np.asarray(paths, dtype=float)
    f = scene.flange_position(paths.reshape(-1, 6)).reshape(*paths.shape[:-1], 3)
    return np.linalg.norm(np.diff(f, axis=-2), axis=-1).sum(axis=-1)


def flange_length(scene: Scene, path: np.ndarray, max_step: float | None = None) -> float:
    """Flange path length (m) of a joint path: along its waypoints (``max_step=None``: the
    chords between the vertices' flange positions), or along the motion the robot makes, each
    straight joint segment subdivided so that no joint moves more than ``max_step`` rad (the
    dense check's postures: a straight joint motion bends the flange's path, so the chords
    undercount it, the more the sparser the path)."""
    path = np.atleast_2d(np.asarray(path, dtype=float))
    if max_step is not None:
        path = dense_postures(path, max_step)
    return float(flange_lengths(scene, path[None])[0])


def path_is_free_early(
    scene: Scene,
    path: np.ndarray,
    max_step: float = 0.01,
    stride: int = 16,
    waypoints_free: bool = False,
) -> tuple[bool, int]:
    """The dense check's verdict on a joint path with an early exit: every ``stride``-th of its
    postures (:func:`dense_postures`) in one call first, then the others. The same postures
    and verdict as :func:`segment_collisions`; a colliding path usually costs 1/stride of them.
    ``waypoints_free``: the caller has found every waypoint of ``path`` free already (with this
    scene), so only the postures between them are checked (the same verdict; on a 200-waypoint
    candidate about a third fewer checks). Returns ``(free, checks)``."""
    postures = dense_postures(path, max_step)
    if waypoints_free:
        steps = _segment_steps(np.diff(np.atleast_2d(path), axis=0), max_step)
        inner = np.ones(len(postures), dtype=bool)
        inner[0] = False
        inner[np.cumsum(steps)] = False  # each segment's end: the next waypoint
        postures = postures[inner]
        if not len(postures):
            return True, 0
    coarse = np.zeros(len(postures), dtype=bool)
    coarse[::stride] = True
    coarse[-1] = True
    if scene.collides(postures[coarse]).any():
        return False, int(coarse.sum())
    return not scene.collides(postures[~coarse]).any(), len(postures)


def colliding_stretches(segment_collides: np.ndarray) -> list[tuple[int, int]]:
    """Waypoint index pairs (a, b) around each run of colliding segments: a is the start of the
    run's first segment, b the end of its last (both free postures unless a run reaches an end)."""
    bad = np.asarray(segment_collides, dtype=bool)
    stretches = []
    k = 0
    while k < len(bad):
        if bad[k]:
            a = k
            while k < len(bad) and bad[k]:
                k += 1
            stretches.append((a, k))
        else:
            k += 1
    return stretches


@dataclass(frozen=True)
class CagResult:
    """Outcome of the collision avoidance guarantee on one generated path."""

    path: np.ndarray | None
    """(T', 6) densely collision-free path from start to goal, or None when the repair failed."""
    needed: bool
    """True when the input path collided (a repair was attempted)."""
    stretches: int
    """Colliding stretches found (each replaced by an RRT-Connect path)."""
    time_s: float
    """Wall time: dense check + RRT-Connect per stretch + shortcut + dense verification."""
    checks: int
    """Single-posture collision checks, all steps together."""
    status: str
    """``free`` (no repair needed), ``repaired``, or why it failed."""

    @property
    def solved(self) -> bool:
        return self.path is not None


def _shortcut(scene, path, lo, hi, resolution, seed):
    """OMPL's vertex-reducing shortcut (random pairs joined by straight, checked motions) on
    ``path[lo:hi + 1]``; returns the new path and the validity checks it spent."""
    ob, og, ou = _ompl()
    checker = _Checker(scene, resolution)
    _seed(ou, seed)
    space, info, _validator = checker.space_information(ob)
    info.setup()
    window = og.PathGeometric(info)
    for posture in path[lo : hi + 1]:
        s = space.allocState()
        for i in _JOINTS:
            s[i] = float(posture[i])
        window.append(s)
    og.PathSimplifier(info).reduceVertices(window)
    kept = np.array(
        [[window.getState(k)[i] for i in _JOINTS] for k in builtins.range(window.getStateCount())]
    )
    kept[0], kept[-1] = path[lo], path[hi]
    return np.concatenate([path[:lo], kept, path[hi + 1 :]]), checker.checks


def direct_rrtconnect(
    scene: Scene,
    start: np.ndarray,
    goal: np.ndarray,
    timeout_s: float,
    seed: int,
    max_step: float = 0.01,
    resolution: float = DEFAULT_RESOLUTION,
    range: float | None = None,  # noqa: A002 - OMPL's name
    simplify: bool = True,
) -> tuple[np.ndarray | None, int, str]:
    """Start over: RRT-Connect start -> goal (:func:`plan_ompl`, seeded, ``simplify``), its
    path checked densely at ``max_step`` where OMPL's own motion checks do not already make it
    so (a simplified path, or a finer step than ``resolution``). Returns (the path or None,
    checks spent, OMPL's status); the last resort of :func:`cag_repair` and the planner's
    detour restart."""
    sub = plan_ompl(
        scene, start, goal, "rrtconnect", timeout_s, seed, range, resolution, simplify=simplify
    )
    checks, ok = sub.checks, sub.solved
    # an unsimplified OMPL path is its tree's edges, each checked by our motion validator
    # with the dense rule (module doc): re-checking it is needed only at another step
    if ok and (simplify or max_step < resolution):
        _, seg, spent = segment_collisions(scene, sub.path, max_step)
        checks += spent
        ok = not seg.any()
    return (sub.path if ok else None), checks, sub.status


def cag_repair(
    scene: Scene,
    path: np.ndarray,
    start: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    timeout_s: float = 60.0,
    seed: int = 0,
    max_step: float = 0.01,
    resolution: float = DEFAULT_RESOLUTION,
    shortcut_margin: int = 10,
    range: float | None = None,  # noqa: A002 - OMPL's name
    fallback: bool = True,
    stretch_share: float = 0.1,
    widenings: int = 2,
    direct_reserve: float = 0.5,
    stretch_budget_s: float | None = None,
    max_stretches: int | None = None,
    max_span: float | None = None,
    shortcut: bool = True,
    direct_simplify: bool = True,
) -> CagResult:
    """Make a generated joint path (T, 6) collision-free (paper §Collision Avoidance Guarantee).

    With ``start``/``goal`` given, the exact postures are joined to the path's ends first (the
    generator reproduces them only to within its reconstruction error). Then: dense check (no
    joint moves more than ``max_step`` between checked postures); every colliding stretch,
    between the free postures before and after it, is replaced by a seeded RRT-Connect path;
    each repaired window plus ``shortcut_margin`` waypoints either side is shortcut; the joined
    path is verified densely. A repair that cannot finish within ``timeout_s`` (all stretches
    together) or fails verification returns ``path=None``: a failure, to be counted.

    Fallback (``fallback=True``; ``False`` is the paper's CAG alone): each stretch gets at most
    ``stretch_share`` x ``timeout_s`` per attempt; a stretch not repaired in that time has its
    window widened (by its own width, to free postures farther out, taking in stretches it
    meets) up to ``widenings`` times; all stretches together may use the cap less
    ``direct_reserve`` x ``timeout_s``. When that fails too, or the joined path fails the
    verification, RRT-Connect plans start -> goal directly in the time left, simplified, with
    ``seed`` (the same call as a plain RRT-Connect query with that seed, given at least the
    reserve), and the result is checked densely. A stretch solved at its first attempt gets the
    path it got before (same seed; only the cap per attempt is shorter).

    Repair policy (issue 23, never much slower than starting over): ``max_stretches`` (None: no
    limit) sends a path with more colliding stretches straight to the direct RRT-Connect, and
    so does ``max_span`` (rad, None: no limit) when the stretches together span more than that
    (the sum over stretches of the largest joint move between their free ends: a bridge that
    long costs about what start -> goal does);
    ``stretch_budget_s`` (None: no limit) bounds the time of all stretch repairs together (from
    the call's start), after which the direct RRT-Connect runs in the time left. ``shortcut``
    False skips OMPL's shortcut of the repaired windows (the caller shortens the whole path);
    ``direct_simplify`` False leaves the direct path unsimplified (likewise).
    """
    t0 = time.perf_counter()
    # generated paths may sit 1e-7 rad outside the ranges (float32): clip, don't reject
    path = np.clip(np.atleast_2d(np.asarray(path, dtype=float)), JOINT_LOWER, JOINT_UPPER)
    parts = [path]
    if start is not None and not np.array_equal(path[0], start):
        parts.insert(0, np.asarray(start, dtype=float)[None])
    if goal is not None and not np.array_equal(path[-1], goal):
        parts.append(np.asarray(goal, dtype=float)[None])
    path = np.concatenate(parts)
    waypoint, segment, checks = segment_collisions(scene, path, max_step)

    def result(p, needed, n, status):
        return CagResult(p, needed, n, time.perf_counter() - t0, checks, status)

    if waypoint[0] or waypoint[-1]:
        return result(None, True, 0, ("start" if waypoint[0] else "goal") + " collides")
    stretches = colliding_stretches(segment)
    if not stretches:
        return result(path, False, 0, "free")
    free = ~waypoint
    reserve = direct_reserve * timeout_s if fallback else 0.0
    widenings = widenings if fallback else 0
    checks_box = [checks]

    def direct(reason: str) -> CagResult:
        """Last resort: RRT-Connect from start to goal in the time left (simplified)."""
        left = timeout_s - (time.perf_counter() - t0)
        if not fallback or left <= 0:
            return CagResult(
                None, True, len(stretches), time.perf_counter() - t0, checks_box[0], reason
            )
        found, spent, ompl_status = direct_rrtconnect(
            scene, path[0], path[-1], left, seed, max_step, resolution, range, direct_simplify
        )
        checks_box[0] += spent
        ok = found is not None
        status = f"direct RRT-Connect after {reason}" if ok else f"{reason}; direct {ompl_status}"
        return CagResult(
            found,
            True,
            len(stretches),
            time.perf_counter() - t0,
            checks_box[0],
            status,
        )

    if max_stretches is not None and len(stretches) > max_stretches and fallback:
        return direct(f"{len(stretches)} colliding stretches")
    span = sum(float(np.abs(path[b] - path[a]).max()) for a, b in stretches)
    if max_span is not None and span > max_span and fallback:
        return direct(f"colliding stretches spanning {span:.2f} rad")
    pieces, windows, last = [], [], 0
    length = 0
    i = 0
    while i < len(stretches):
        a, b = stretches[i]
        j = i  # the last stretch this window covers
        for attempt in builtins.range(1 + widenings):
            left = timeout_s - reserve - (time.perf_counter() - t0)
            if stretch_budget_s is not None and fallback:
                left = min(left, stretch_budget_s - (time.perf_counter() - t0))
            if left <= 0:
                return direct(f"timeout before stretch {i}")
            # no OMPL simplification here: the shortcut below covers the stretch and its seams
            sub = plan_ompl(
                scene,
                path[a],
                path[b],
                "rrtconnect",
                min(stretch_share * timeout_s, left) if fallback else left,
                seed + i + 1000 * attempt,
                range,
                resolution,
                simplify=False,
            )
            checks_box[0] += sub.checks
            if sub.solved:
                break
            if attempt == widenings:
                return direct(f"stretch {i}: RRT-Connect {sub.status}")
            # the free postures next to the stretch may sit in a narrow passage: widen the
            # window by its own width to free postures farther out (swallowing stretches met)
            w = max(1, b - a)
            floor = max(0, last - 1)  # path[last - 1] is the previous window's free end
            a = max(floor, a - w)
            while a > floor and not free[a]:
                a -= 1
            b = min(len(path) - 1, b + w)
            while j + 1 < len(stretches) and stretches[j + 1][0] <= b:
                j += 1
                b = max(b, stretches[j][1])
            while b < len(path) - 1 and not free[b]:
                b += 1
        shared = a < last  # the window starts at the previous window's free end
        if not shared:
            pieces.append(path[last:a])
            length += a - last
        bridge = sub.path[1:] if shared else sub.path  # no repeated posture
        windows.append((length - shared, length + len(bridge) - 1))
        pieces.append(bridge)
        length += len(bridge)
        last = b + 1
        i = j + 1
    pieces.append(path[last:])
    joined = np.concatenate(pieces)
    checks = checks_box[0]
    # shortcut from the last window back, so earlier window indices stay valid
    for lo, hi in reversed(windows if shortcut else []):
        lo, hi = max(0, lo - shortcut_margin), min(len(joined) - 1, hi + shortcut_margin)
        joined, spent = _shortcut(scene, joined, lo, hi, resolution, seed)
        checks += spent
    _, seg_after, spent = segment_collisions(scene, joined, max_step)
    checks += spent
    if seg_after.any():
        checks_box[0] = checks
        return direct("repaired path failed dense verification")
    return result(joined, True, len(stretches), "repaired")


# ----------------------------------------------------------------------------------- candidates
@dataclass(frozen=True)
class CandidateCheck:
    """Which of K candidate joint paths is collision-free, checked cheaply first."""

    chosen: int | None
    """Index of the best densely free candidate (first free in ``order``), or None."""
    colliding: np.ndarray
    """(K,) colliding waypoints seen per candidate (the coarse pass counts all of a candidate's
    coarse waypoints; a fine pass stops at its first hit): the fallback ranks by it."""
    dense_checked: int
    """Candidates that reached the dense check."""
    checks: int
    """Single-posture collision checks, all passes together."""

    def fewest_colliding(self, order: np.ndarray) -> int:
        """The candidate CAG starts from when none is free: fewest colliding waypoints seen,
        ties broken by ``order`` (the objective's ranking)."""
        rank = np.empty(len(order), dtype=int)
        rank[np.asarray(order)] = np.arange(len(order))
        return int(np.lexsort((rank, self.colliding))[0])


def check_candidates(
    scene: Scene,
    paths: np.ndarray,
    order: np.ndarray | None = None,
    max_step: float = 0.01,
    stride: int = 8,
    coarse_done: bool = False,
) -> CandidateCheck:
    """Find the best collision-free path among candidates ``paths`` (K, T, 6) radians.

    Three passes, cheapest first: (1) every ``stride``-th waypoint (and the last) of all K
    candidates in one call; (2) for candidates free there, in ``order`` (best first; default
    0..K-1), the remaining waypoints, stopping at the first collision; (3) the dense check
    (:func:`segment_collisions`, step ``max_step``) of those free at every waypoint, stopping
    at the first that passes. The chosen candidate is therefore densely free, and no candidate
    ranked before it is. The verdict on any one candidate is that of the dense check alone.
    ``coarse_done``: the caller found every candidate free at the coarse waypoints already
    (pass 1 skipped).
    """
    paths = np.asarray(paths, dtype=float)
    k, t = paths.shape[:2]
    order = np.arange(k) if order is None else np.asarray(order)
    coarse = np.unique(np.r_[np.arange(0, t, max(1, stride)), t - 1])
    if coarse_done:
        colliding, checks = np.zeros(k, dtype=int), 0
    else:
        hit = scene.collides(paths[:, coarse].reshape(-1, 6)).reshape(k, len(coarse))
        colliding, checks = hit.sum(axis=1), hit.size
    fine = np.setdiff1d(np.arange(t), coarse)
    dense = 0
    for c in map(int, order):
        if colliding[c]:
            continue
        for lo in builtins.range(0, len(fine), _CHUNK):
            part = scene.collides(paths[c, fine[lo : lo + _CHUNK]])
            checks += len(part)
            if part.any():
                colliding[c] = int(part.sum())
                break
        if colliding[c]:
            continue
        dense += 1
        free, spent = path_is_free_early(scene, paths[c], max_step, waypoints_free=True)
        checks += spent
        if free:
            return CandidateCheck(c, colliding, dense, checks)
        colliding[c] = 1  # free waypoints, colliding between them
    return CandidateCheck(None, colliding, dense, checks)


# ----------------------------------------------------------------------------------- shortening
#: How a found path is shortened: our own dense-checked shortcut, OMPL's ``PathSimplifier``
#: (what the RRT-Connect baseline gets) or not at all.
SHORTEN_METHODS = ("shortcut", "ompl", "none")


def joint_length(path: np.ndarray) -> float:
    """Joint-space length (rad) of a polyline (T, 6): the sum of its segments' L2 norms."""
    path = np.atleast_2d(np.asarray(path, dtype=float))
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


@dataclass(frozen=True)
class ShortenResult:
    """A densely free path shortened from a densely free one."""

    path: np.ndarray
    """(T', 6) the shortened path, the same exact ends, densely free (or the input unchanged)."""
    method: str
    checks: int
    """Single-posture collision checks spent (the final dense verification included)."""
    seconds: float
    length_before: float
    """Joint-space length (rad) of the input."""
    length: float
    """Joint-space length (rad) of the result (<= ``length_before``)."""
    shortcuts: int
    """Shortcuts taken (straight replacements of a stretch of the path)."""


def _dedupe(path: np.ndarray) -> np.ndarray:
    keep = np.r_[True, np.abs(np.diff(path, axis=0)).max(axis=1) > 1e-12]
    return path[keep]


def _pick_pair(scene, out, seg, cum, rng, pick, pairs, flange):
    """A point pair on the polyline ``out`` (segment norms ``seg``, their cumulative sum
    ``cum``) for a shortcut, as (k1, k2, p1, p2), the points' segment indices first; None when
    no pair drawn lies on two segments. ``pick="uniform"``: one pair uniform in the length;
    else, of ``pairs`` such pairs, the one a shortcut would shorten most: ``joint``, the path
    length between them minus their distance (rad); ``flange``, the same of the flange's path
    (``flange``: the vertices' flange positions, the flange taken as linear between them)
    against the flange distance of the two points (m); None also when none of them would
    (gain <= 0: a straight joint motion can lengthen the flange's path)."""
    pairs = 1 if pick == "uniform" else pairs
    s12 = np.sort(rng.uniform(0.0, cum[-1], (pairs, 2)), axis=1)
    k = np.minimum(np.searchsorted(cum, s12, side="right") - 1, len(seg) - 1)  # (pairs, 2)
    ok = k[:, 1] > k[:, 0]
    if not ok.any():
        return None
    s12, k = s12[ok], k[ok]
    frac = (s12 - cum[k]) / np.maximum(seg[k], 1e-12)  # (n, 2)
    p = out[k] + frac[..., None] * (out[k + 1] - out[k])  # (n, 2, 6)
    if pick == "uniform":
        gain = np.zeros(1)
    elif pick == "joint":
        gain = (s12[:, 1] - s12[:, 0]) - np.linalg.norm(p[:, 1] - p[:, 0], axis=1)
    else:
        fseg = np.linalg.norm(np.diff(flange, axis=0), axis=1)
        fcum = np.r_[0.0, np.cumsum(fseg)]
        arc = np.diff(fcum[k] + frac * fseg[k], axis=1)[:, 0]
        ends = scene.flange_position(p.reshape(-1, 6)).reshape(-1, 2, 3)
        gain = arc - np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
    i = int(np.argmax(gain))
    if pick != "uniform" and not gain[i] > 0:  # no drawn pair would shorten it: no try
        return None
    return int(k[i, 0]), int(k[i, 1]), p[i, 0], p[i, 1]


def shortcut_path(
    scene: Scene,
    path: np.ndarray,
    max_step: float = DEFAULT_RESOLUTION,
    budget_s: float | None = 0.05,
    seed: int = 0,
    tries: int = 16,
    rounds: int = 2,
    shortcut_until: float = 0.7,
    pick: str = "flange",
    pairs: int = 8,
) -> ShortenResult:
    """Shorten a densely free joint path (T, 6): greedy farthest reach, random shortcuts, then
    its corners rounded.

    (1) From the start, the farthest waypoint reachable in a straight, densely free motion
    (:meth:`_Checker.motion_free`, the dense-check rule, coarse samples first with an early
    exit) is found by a binary search over the later waypoints, and the path jumps there; the
    same from that waypoint on, to the goal. (2) Up to ``tries`` pairs of points on the path
    (on different segments) are joined straight when that motion is free (OMPL's
    ``shortcutPath`` on our check), cutting the corners left by (1); the shortcut is checked
    first, then the two pieces of the segments it leaves from and arrives on. Every segment of
    the result has thus passed the dense check itself. Each try's pair: ``pick="uniform"``, one
    pair uniform in the path's length (OMPL's choice); ``"joint"`` / ``"flange"``, the best of
    ``pairs`` such pairs by what the shortcut would save in joint-space length / in the flange's
    path length (the flange taken as linear between the vertices; the default: Table 3's
    length is the flange's, and a straight joint motion can lengthen it; reports/shortening.md).
    (1) stops at ``budget_s`` with what it has (the rest of the path unchanged), (2) at
    ``shortcut_until`` of it; (3) up to ``rounds`` rounds of
    :func:`round_corners` (Chaikin, cut 1/4: TOPP-RA's duration falls by ~4-7 % over the path
    with sharp corners, measured) until ``budget_s``, when (1) reached the goal and 30 % of the
    budget is left, verified densely (a round is ~5 ms here: the budget may be overrun by one
    round and the check). ``budget_s=None``: no clock, all of (1), ``tries`` and ``rounds``
    (the result then depends on the inputs alone).
    Seeded.
    """
    if pick not in ("uniform", "joint", "flange"):
        raise InputError(f"shortcut pick {pick!r}: expected uniform, joint or flange")
    t0 = time.perf_counter()
    original = np.asarray(path, dtype=float)
    path = _dedupe(original)
    before = joint_length(path)
    checker = _Checker(scene, max_step)
    if budget_s is None:
        budget_s = float("inf")
    deadline = t0 + max(0.0, budget_s)
    n = len(path)
    if n <= 2:
        return ShortenResult(original, "shortcut", 0, time.perf_counter() - t0, before, before, 0)
    keep, i, cuts, reached = [0], 0, 0, False
    while i < n - 1:
        if time.perf_counter() > deadline:
            keep.extend(range(i + 1, n))
            break
        if checker.motion_free(path[i], path[n - 1]):
            keep.append(n - 1)
            reached = True  # (1) finished within the budget
            cuts += n - 1 - i > 1
            break
        # the farthest waypoint reachable by the coarse check (cheap), then that one hop
        # checked densely; where the dense check disagrees, the dense binary search below it
        lo, hi = i + 1, n - 1  # path[i] -> path[i + 1] free (a segment of the input path)
        while True:
            while hi - lo > 1 and time.perf_counter() <= deadline:
                mid = (lo + hi) // 2
                if checker.motion_free(path[i], path[mid], coarse_only=True):
                    lo = mid
                else:
                    hi = mid
            if lo == i + 1 or checker.motion_free(path[i], path[lo]):
                break
            # the coarse pick collides densely: the coarse search again below it (a dense
            # search there would pay a whole dense check for every free probe)
            lo, hi = i + 1, lo
        cuts += lo - i > 1
        keep.append(lo)
        i = lo
    out = path[keep]
    rng = np.random.default_rng(seed)
    flange = scene.flange_position(out) if pick == "flange" and len(out) >= 3 else None
    for _ in builtins.range(tries):
        if len(out) < 3 or time.perf_counter() > t0 + shortcut_until * budget_s:
            break
        seg = np.linalg.norm(np.diff(out, axis=0), axis=1)
        cum = np.r_[0.0, np.cumsum(seg)]
        picked = _pick_pair(scene, out, seg, cum, rng, pick, pairs, flange)
        if picked is None:
            continue
        k1, k2, p1, p2 = picked
        # the new segments: the shortcut and the two pieces of the segments it leaves from and
        # arrives on, each checked by the dense rule itself (so the result needs no re-check);
        # the shortcut first: it is the one that collides when any does, and its coarse postures
        # usually find that at a fraction of the pieces' dense cost
        if (
            checker.motion_free(p1, p2)
            and checker.motion_free(out[k1], p1)
            and checker.motion_free(p2, out[k2 + 1])
        ):
            out = _dedupe(np.concatenate([out[: k1 + 1], p1[None], p2[None], out[k2 + 1 :]]))
            cuts += 1
            if flange is not None:
                flange = scene.flange_position(out)
    checks = checker.checks
    if rounds and reached and time.perf_counter() < deadline - 0.3 * budget_s:
        out, spent = round_corners(scene, out, max_step, rounds, deadline=deadline)
        checks += spent
    out = out.copy()
    out[0], out[-1] = original[0], original[-1]
    elapsed = time.perf_counter() - t0
    return ShortenResult(out, "shortcut", checks, elapsed, before, joint_length(out), cuts)


def round_corners(
    scene: Scene,
    path: np.ndarray,
    max_step: float = DEFAULT_RESOLUTION,
    rounds: int = 2,
    cut: float = 0.25,
    deadline: float | None = None,
) -> tuple[np.ndarray, int]:
    """Chaikin corner cutting on a densely free polyline: each interior vertex v between a and
    c becomes v + cut (a - v), v + cut (c - v) where the straight motion between those two is
    densely free (else v stays); ``rounds`` times (the limit is a quadratic B-spline, which
    TOPP-RA can run through without stopping at every corner). The result is verified densely
    once (:func:`path_is_free_early`); should that fail, the input comes back. ``deadline``
    (perf_counter) is looked at between rounds. Returns (path, checks)."""
    checker = _Checker(scene, max_step)
    out = np.asarray(path, dtype=float)
    for _ in builtins.range(rounds):
        if len(out) < 3 or (deadline is not None and time.perf_counter() > deadline):
            break
        pts = [out[0]]
        for k in builtins.range(1, len(out) - 1):
            a, v, c = out[k - 1], out[k], out[k + 1]
            p1, p2 = v + cut * (a - v), v + cut * (c - v)
            checker.checks += 1
            if not scene.collides(p1)[0] and checker.motion_free(p1, p2):
                pts += [p1, p2]
            else:
                pts.append(v)
        pts.append(out[-1])
        out = np.array(pts)
    if len(out) == len(path):
        return np.asarray(path, dtype=float), checker.checks
    free, spent = path_is_free_early(scene, out, max_step)
    return (out if free else np.asarray(path, dtype=float)), checker.checks + spent


def simplify_ompl(
    scene: Scene,
    path: np.ndarray,
    max_step: float = DEFAULT_RESOLUTION,
    budget_s: float | None = 0.05,
    seed: int = 0,
) -> ShortenResult:
    """OMPL's ``PathSimplifier.simplify`` (vertex reduction, shortcuts, B-spline smoothing,
    close-vertex collapsing: what ``SimpleSetup.simplifySolution`` gives the RRT-Connect
    baseline) on a densely free path, with our motion check, for at most ``budget_s``; the
    result is verified densely (the input returned should that fail)."""
    t0 = time.perf_counter()
    original = np.asarray(path, dtype=float)
    path = _dedupe(original)
    before = joint_length(path)
    if len(path) <= 2:
        return ShortenResult(original, "ompl", 0, time.perf_counter() - t0, before, before, 0)
    ob, og, ou = _ompl()
    checker = _Checker(scene, max_step)
    _seed(ou, seed)
    space, info, _validator = checker.space_information(ob)
    info.setup()
    geometric = og.PathGeometric(info)
    for posture in path:
        s = space.allocState()
        for i in _JOINTS:
            s[i] = float(posture[i])
        geometric.append(s)
    # no clock (None): OMPL's simplify has a time cap only; 1 s is far beyond what it uses here
    limit = 1.0 if budget_s is None else budget_s
    og.PathSimplifier(info).simplify(geometric, float(max(limit, 1e-4)))
    out = np.array(
        [
            [geometric.getState(k)[i] for i in _JOINTS]
            for k in builtins.range(geometric.getStateCount())
        ]
    )
    out[0], out[-1] = original[0], original[-1]
    _, seg_hit, spent = segment_collisions(scene, out, max_step)
    checks = checker.checks + spent
    if seg_hit.any() or joint_length(out) > before:
        out = original
    elapsed = time.perf_counter() - t0
    cuts = int(len(out) < len(path))
    return ShortenResult(out, "ompl", checks, elapsed, before, joint_length(out), cuts)


def shorten_path(
    scene: Scene,
    path: np.ndarray,
    method: str = "shortcut",
    max_step: float = DEFAULT_RESOLUTION,
    budget_s: float | None = 0.05,
    seed: int = 0,
) -> ShortenResult:
    """Shorten a densely free path with ``method`` (:data:`SHORTEN_METHODS`) in ``budget_s``."""
    if method == "shortcut":
        return shortcut_path(scene, path, max_step, budget_s, seed)
    if method == "ompl":
        return simplify_ompl(scene, path, max_step, budget_s, seed)
    if method == "none":
        length = joint_length(path)
        return ShortenResult(np.asarray(path, dtype=float), "none", 0, 0.0, length, length, 0)
    raise InputError(f"shorten method {method!r}: expected one of {', '.join(SHORTEN_METHODS)}")
