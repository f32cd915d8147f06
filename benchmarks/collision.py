"""Collision benchmark: µs per posture for the scene's queries beside a bare MuJoCo loop.

Run: ``.venv/bin/python benchmarks/collision.py [--n 20000]``. Prints a table and writes
``benchmarks/results/collision.json``. All timings come from one process on the same postures;
the floor is a bare ``mj_kinematics`` + ``mj_collision`` loop over the same compiled model.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import mujoco
import numpy as np

from latentcgan.files import write_json
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER, Condition, Scene


def bare_loop(model, data, qadr, thetas) -> None:
    for q in thetas:
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)


def best_of(fn, repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20000, help="postures per measurement")
    parser.add_argument("--out", default="benchmarks/results/collision.json")
    args = parser.parse_args()

    scene = Scene(Condition(0.65, 0.0, 0.55))
    thetas = np.random.default_rng(0).uniform(JOINT_LOWER, JOINT_UPPER, size=(args.n, 6))
    n = args.n
    qadr = scene.joint_qpos
    rows = {
        "floor: kinematics+collision (margin model)": best_of(
            lambda: bare_loop(scene.model, scene.data, qadr, thetas)
        ),
        "floor: kinematics+collision (margin-free model)": best_of(
            lambda: bare_loop(scene._bool_model, scene._bool_data, qadr, thetas)
        ),
        "Scene.check (kinds + clearances)": best_of(lambda: scene.check(thetas)),
        "Scene.collides (any kind, bool)": best_of(lambda: scene.collides(thetas)),
        "Scene.flange_position (FK)": best_of(lambda: scene.flange_position(thetas)),
    }
    us = {k: v / n * 1e6 for k, v in rows.items()}
    depth_ms = {s: best_of(lambda s=s: scene.depth_image(supersample=s)) * 1e3 for s in (1, 3)}
    floor = us["floor: kinematics+collision (margin model)"]
    floor_free = us["floor: kinematics+collision (margin-free model)"]
    print(f"{'query':<50} {'µs/posture':>11} {'÷ floor':>8} {'÷ free floor':>13}")
    for k, v in us.items():
        print(f"{k:<50} {v:>11.2f} {v / floor:>8.2f} {v / floor_free:>13.2f}")
    for s, ms in depth_ms.items():
        print(f"{f'depth image 60x80, {s}x{s} rays/pixel':<50} {ms * 1e3:>11.0f} (per image)")
    result = {
        "machine": {"processor": platform.processor(), "python": platform.python_version()},
        "mujoco": mujoco.__version__,
        "postures": n,
        "us_per_posture": us,
        "ratio_to_floor": {k: v / floor for k, v in us.items()},
        "ratio_to_margin_free_floor": {k: v / floor_free for k, v in us.items()},
        "depth_image_ms": {f"supersample_{s}": ms for s, ms in depth_ms.items()},
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, result)
    print(json.dumps({"written": args.out}))


if __name__ == "__main__":
    main()
