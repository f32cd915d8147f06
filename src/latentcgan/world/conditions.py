"""The 5 x 9 x 11 grid of shelf conditions and its chessboard train / test / unused split (SPEC §1).

Positions (i over x, j over y) alternate like a chessboard, (i + j) even -> train; heights k
even -> train. Train = train positions x train heights (138), test = test positions x test
heights (110); the other 247 grid points are ``unused`` and make an extra held-out set.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from latentcgan.world.scene import Condition, Scene

X_VALUES = np.linspace(0.60, 0.70, 5)
Y_VALUES = np.linspace(-0.10, 0.10, 9)
H_VALUES = np.linspace(0.50, 0.60, 11)
SPLITS = ("train", "test", "unused")


@dataclass(frozen=True)
class GridCondition:
    """One grid point: its indices, its split and its physical condition."""

    index: int  # position in the grid's row-major order (i, j, k)
    i: int
    j: int
    k: int
    split: str

    @property
    def condition(self) -> Condition:
        return Condition(
            float(np.round(X_VALUES[self.i], 6)),
            float(np.round(Y_VALUES[self.j], 6)),
            float(np.round(H_VALUES[self.k], 6)),
        )


def split_of(i: int, j: int, k: int) -> str:
    """The chessboard split of grid indices (i over x, j over y, k over h)."""
    position_train = (i + j) % 2 == 0
    height_train = k % 2 == 0
    if position_train and height_train:
        return "train"
    if not position_train and not height_train:
        return "test"
    return "unused"


def grid() -> list[GridCondition]:
    """All 495 grid conditions in row-major (i, j, k) order."""
    out = []
    for i in range(len(X_VALUES)):
        for j in range(len(Y_VALUES)):
            for k in range(len(H_VALUES)):
                out.append(GridCondition(len(out), i, j, k, split_of(i, j, k)))
    return out


def conditions(split: str) -> list[GridCondition]:
    """Grid conditions of one split (``train``, ``test`` or ``unused``), in grid order."""
    if split not in SPLITS:
        raise ValueError(f"split {split!r}: expected one of {SPLITS}")
    return [g for g in grid() if g.split == split]


def depth_images(
    items: list[GridCondition], scene: Scene | None = None, supersample: int = 3
) -> np.ndarray:
    """Depth images (N, 60, 80) float32 of grid conditions, rendered with one scene."""
    scene = scene or Scene()
    out = np.empty((len(items), 60, 80), dtype=np.float32)
    for n, g in enumerate(items):
        scene.set_condition(g.condition)
        out[n] = scene.depth_image(supersample)
    return out


def conditions_table(scene: Scene | None = None, supersample: int = 3) -> dict[str, np.ndarray]:
    """Everything about the grid as arrays (what ``data/conditions.npz`` holds).

    ``values`` (495, 3) x, y, h in metres; ``indices`` (495, 3) i, j, k; ``split`` (495,) str;
    ``depth`` (495, 60, 80) float32.
    """
    items = grid()
    return {
        "values": np.array([g.condition.as_array() for g in items]),
        "indices": np.array([(g.i, g.j, g.k) for g in items], dtype=np.int64),
        "split": np.array([g.split for g in items]),
        "depth": depth_images(items, scene, supersample),
    }
