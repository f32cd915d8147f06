"""Collision benchmark: µs per posture for the scene's queries beside a bare MuJoCo loop.

Run: ``.venv/bin/python benchmarks/collision.py [--n 20000]``. Prints a table and writes
``benchmarks/results/collision.json``. All timings come from one process on the same postures;
the floor is a bare ``mj_kinematics`` + ``mj_collision`` loop over the same compiled model.

Parallel checks (issue 12): the same postures split over 2 threads (one Scene, hence one MjData,
each) and over 2 worker processes (a pool made before the clock, postures sent and verdicts
returned inside it). Whether the bindings release the GIL is tested directly: one thread runs a
single long ``mj_collision`` (a model of many overlapping spheres) while the main thread counts
Python loop iterations; a count that advances during the call means the GIL was released.
The figures depend on what else runs: on the 2-core team machine one core is taken by a
training run all session, so 2 workers compete with it.
"""

from __future__ import annotations

import argparse
import json
import platform
import threading
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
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


_WORKER_SCENE = None


def _worker_init() -> None:
    global _WORKER_SCENE
    _WORKER_SCENE = Scene(Condition(0.65, 0.0, 0.55))


def _worker_collides(thetas: np.ndarray) -> np.ndarray:
    return _WORKER_SCENE.collides(thetas)


def gil_released_by_mj_collision(spheres: int = 600) -> dict:
    """Run one long mj_collision in a thread and count main-thread Python iterations meanwhile."""
    bodies = "".join(
        f'<geom type="sphere" size="0.1" pos="{0.001 * i} 0 0" contype="1" conaffinity="1"/>'
        for i in range(spheres)
    )
    model = mujoco.MjModel.from_xml_string(
        f"<mujoco><size memory='200M'/>"
        f"<worldbody><body><freejoint/>{bodies}</body>{bodies}</worldbody></mujoco>"
    )
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    t = time.perf_counter()
    mujoco.mj_collision(model, data)
    alone = time.perf_counter() - t
    contacts = int(data.ncon)
    done = threading.Event()
    counts = [0]

    def work():
        mujoco.mj_collision(model, data)
        done.set()

    th = threading.Thread(target=work)
    t = time.perf_counter()
    th.start()
    while not done.is_set():
        counts[0] += 1
    th.join()
    return {
        "one_call_ms": alone * 1e3,
        "call_in_thread_ms": (time.perf_counter() - t) * 1e3,
        "main_thread_iterations_during_call": counts[0],
        "contacts": contacts,
        # iterations in a bare Python loop run ~1e7/s: a held GIL allows only a few switches
        "released": counts[0] > 0.2 * 1e7 * alone,
    }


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
    # 2 threads, one Scene (MjData) each, and 2 processes (pool started before the clock)
    scenes = [scene, Scene(Condition(0.65, 0.0, 0.55))]
    halves = np.array_split(thetas, 2)
    with ThreadPoolExecutor(2) as pool:
        serial = scene.collides(thetas)

        def threads():
            parts = list(pool.map(lambda a: a[0].collides(a[1]), zip(scenes, halves, strict=True)))
            return np.concatenate(parts)

        assert np.array_equal(threads(), serial)
        rows["Scene.collides, 2 threads"] = best_of(threads)
    with ProcessPoolExecutor(2, initializer=_worker_init) as pool:
        list(pool.map(_worker_collides, halves))  # start the workers

        def processes():
            return np.concatenate(list(pool.map(_worker_collides, halves)))

        assert np.array_equal(processes(), serial)
        rows["Scene.collides, 2 processes"] = best_of(processes)
    us = {k: v / n * 1e6 for k, v in rows.items()}
    depth_ms = {s: best_of(lambda s=s: scene.depth_image(supersample=s)) * 1e3 for s in (1, 3)}
    floor = us["floor: kinematics+collision (margin model)"]
    floor_free = us["floor: kinematics+collision (margin-free model)"]
    print(f"{'query':<50} {'µs/posture':>11} {'÷ floor':>8} {'÷ free floor':>13}")
    for k, v in us.items():
        print(f"{k:<50} {v:>11.2f} {v / floor:>8.2f} {v / floor_free:>13.2f}")
    for s, ms in depth_ms.items():
        print(f"{f'depth image 60x80, {s}x{s} rays/pixel':<50} {ms * 1e3:>11.0f} (per image)")
    gil = gil_released_by_mj_collision()
    print(f"GIL released during mj_collision: {gil['released']} ({gil})")
    result = {
        "machine": {"processor": platform.processor(), "python": platform.python_version()},
        "checks_per_s": {k: 1e6 / v for k, v in us.items()},
        "fraction_of_floor": {k: floor / v for k, v in us.items()},
        "gil": gil,
        "load": "the other of the 2 cores runs a training run (the team's) during the measurement",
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
