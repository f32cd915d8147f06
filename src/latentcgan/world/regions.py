"""Start/goal regions of the end effector relative to the shelf (SPEC §4) and a posture sampler.

The four regions are axis-aligned boxes for the **tool flange** (Menagerie's ``attachment_site``)
in the **shelf frame**: origin at the centre of the shelf's footprint on the floor,
(x, y, 0) of the condition, axes parallel to the world's (+x away from the robot, +y left,
+z up). The shelf occupies x in [-0.20, 0.20], y in [-0.40, 0.40], z in [0, 1.20]; it is open
at x = -0.20 (toward the robot), its inner faces are at x = 0.18 (back), y = +-0.38 (sides),
z = 0.02 (bottom) and z = 1.18 (top), and the centre board fills z in [h - 0.02, h].

============  ===============  ===============  =========================
region        x (m)            y (m)            z (m)
============  ===============  ===============  =========================
``left``      [-0.40, 0.00]    [0.45, 0.70]     [0.20, 1.00]
``right``     [-0.40, 0.00]    [-0.70, -0.45]   [0.20, 1.00]
``upper``     [-0.20, 0.10]    [-0.30, 0.30]    [h + 0.02, 1.10]
``bottom``    [-0.20, 0.10]    [-0.30, 0.30]    [0.08, h - 0.04]
============  ===============  ===============  =========================

``left``/``right`` lie beside the shelf, at least 5 cm outside its side panels; ``upper`` and
``bottom`` lie inside it, above and below the centre board, between the opening and 8 cm in
front of the back panel. The z limits of ``upper``/``bottom`` follow the board height h, so the
boxes stay meaningful for any condition, not only the grid's h in [0.50, 0.60].

A **start/goal posture** of a region (paper, §Evaluation of Adaptability: "at least 5 cm away
from the collision") has its flange in the box and

- distance >= ``obstacle_margin`` (5 cm) to the shelf, the floor and the pedestal, and
- distance >= ``self_margin`` (2 cm) between non-adjacent robot links.

A 5 cm self margin cannot be met by any posture of this robot: ``wrist_1_link`` and
``wrist_3_link`` (non-adjacent, joined by the short ``wrist_2_link``) are never more than 4.9 cm
apart (``Scene.min_distance`` of 200 random free postures never exceeded 0.0490 m), hence the
separate, smaller self margin.

Postures are drawn uniformly in the joint ranges and kept when they pass (rejection sampling,
deterministic per generator seed); about 0.2 % (bottom) to 1 % (right) of uniform draws qualify
at the grid's conditions. A region that yields too few postures within the sampling budget raises
:class:`RegionUnreachable`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from latentcgan.errors import InputError
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER, Condition, Scene

REGIONS = ("left", "right", "upper", "bottom")
#: Code of a flange that lies in no region (``classify`` output).
NO_REGION = -1

# Fixed limits (x, y, z) of each box in the shelf frame; ``None`` z limits follow the board (h).
_X_BESIDE = (-0.40, 0.00)
_X_INSIDE = (-0.20, 0.10)
_Z_BESIDE = (0.20, 1.00)
UPPER_ABOVE_BOARD = 0.02  # lowest flange height above the board's top surface
BOTTOM_BELOW_BOARD = 0.04  # highest flange height below the board's top surface (board is 2 cm)
UPPER_TOP = 1.10
BOTTOM_FLOOR = 0.08


def region_boxes(condition: Condition) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Region name -> (lower corner, upper corner) in the shelf frame (metres) for a condition."""
    h = condition.h
    boxes = {
        "left": (_X_BESIDE, (0.45, 0.70), _Z_BESIDE),
        "right": (_X_BESIDE, (-0.70, -0.45), _Z_BESIDE),
        "upper": (_X_INSIDE, (-0.30, 0.30), (h + UPPER_ABOVE_BOARD, UPPER_TOP)),
        "bottom": (_X_INSIDE, (-0.30, 0.30), (BOTTOM_FLOOR, h - BOTTOM_BELOW_BOARD)),
    }
    return {
        name: (np.array([x[0], y[0], z[0]]), np.array([x[1], y[1], z[1]]))
        for name, (x, y, z) in boxes.items()
    }


def world_region_boxes(condition: Condition) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Like :func:`region_boxes` but in the world frame (for drawing them in Rerun/Foxglove)."""
    offset = np.array([condition.x, condition.y, 0.0])
    return {k: (lo + offset, hi + offset) for k, (lo, hi) in region_boxes(condition).items()}


def to_shelf_frame(points: np.ndarray, condition: Condition) -> np.ndarray:
    """World points (..., 3) -> shelf-frame points (the frames differ by a translation only)."""
    return np.asarray(points, dtype=float) - np.array([condition.x, condition.y, 0.0])


def classify(flange: np.ndarray, condition: Condition) -> np.ndarray:
    """Region code per world flange position (N, 3): index into :data:`REGIONS` or NO_REGION.

    The boxes do not overlap, so a point is in at most one region.
    """
    q = np.atleast_2d(to_shelf_frame(flange, condition))
    out = np.full(len(q), NO_REGION, dtype=np.int64)
    for code, (lo, hi) in enumerate(region_boxes(condition).values()):
        out[np.all((q >= lo) & (q <= hi), axis=1)] = code
    return out


def region_of_postures(scene: Scene, thetas: np.ndarray) -> np.ndarray:
    """Region code (N,) of the flanges of postures (N, 6) at the scene's current condition."""
    return classify(scene.flange_position(np.atleast_2d(thetas)), scene.condition)


def region_names(codes: np.ndarray) -> list[str]:
    """Region codes -> names (``"none"`` for NO_REGION)."""
    return [REGIONS[c] if c != NO_REGION else "none" for c in np.asarray(codes).ravel()]


def region_code(name: str) -> int:
    """Region name -> code, or :class:`InputError` naming the accepted names."""
    if name not in REGIONS:
        raise InputError(f"region {name!r}: expected one of {', '.join(REGIONS)}")
    return REGIONS.index(name)


class RegionUnreachable(InputError):
    """Too few qualifying postures of a region were found within the sampling budget."""


@dataclass(frozen=True)
class SamplerLimits:
    """What a start/goal posture must satisfy and how hard to look for one."""

    obstacle_margin: float = 0.05
    """Minimum distance (m) to the shelf, floor and pedestal (paper: 5 cm)."""
    self_margin: float = 0.02
    """Minimum distance (m) between non-adjacent robot links (5 cm is unsatisfiable, see above)."""
    max_samples: int = 200_000
    """Uniform joint-space draws per call before giving up (the sampling budget)."""
    batch: int = 4096
    """Draws per batch (one FK pass; candidates in a region are checked afterwards)."""


def is_clear(scene: Scene, theta: np.ndarray, limits: SamplerLimits = SamplerLimits()) -> bool:
    """True when one posture keeps the obstacle and self margins at the scene's condition."""
    r = scene.check(theta)
    if bool(r.collision) or float(min(r.clearance, r.env_clearance)) < limits.obstacle_margin:
        return False
    # obstacles are >= obstacle_margin away, so a smaller min_distance is a self distance
    return scene.min_distance(theta, cap=limits.obstacle_margin) >= limits.self_margin


def sample_region_postures(
    scene: Scene,
    regions: Sequence[str],
    rng: np.random.Generator,
    limits: SamplerLimits = SamplerLimits(),
) -> np.ndarray:
    """One qualifying posture (radians) per entry of ``regions``, as (len(regions), 6).

    Rejection sampling at the scene's current condition: batches of uniform postures, flange
    classified by :func:`classify`, candidates checked with :func:`is_clear` in draw order, so
    the result depends only on the generator's state. A region named twice gets two different
    postures. Raises :class:`RegionUnreachable` after ``limits.max_samples`` draws.
    """
    need = [region_code(r) for r in regions]
    out = np.full((len(need), 6), np.nan)
    todo = list(range(len(need)))
    drawn = 0
    while todo:
        if drawn >= limits.max_samples:
            missing = sorted({regions[i] for i in todo})
            c = scene.condition
            raise RegionUnreachable(
                f"region(s) {', '.join(missing)} at condition ({c.x:.3f}, {c.y:.3f}, {c.h:.3f}): "
                f"no posture with the flange inside and >= {limits.obstacle_margin} m to obstacles "
                f"(>= {limits.self_margin} m self) in {drawn} uniform draws (max_samples)"
            )
        n = min(limits.batch, limits.max_samples - drawn)
        thetas = rng.uniform(JOINT_LOWER, JOINT_UPPER, size=(n, 6))
        drawn += n
        codes = region_of_postures(scene, thetas)
        wanted = {need[i] for i in todo}
        for k in np.flatnonzero(np.isin(codes, list(wanted))):
            slots = [i for i in todo if need[i] == codes[k]]
            if slots and is_clear(scene, thetas[k], limits):
                out[slots[0]] = thetas[k]
                todo.remove(slots[0])
                if not todo:
                    break
    return out
