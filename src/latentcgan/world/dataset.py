"""The training set (`collect` stage): uniform random postures labelled per training condition.

Layout of ``data/dataset/`` (a few compressed shards, not one file per sample):

``shard_NNN.npz`` with, for the n postures of the shard and the C training conditions,
  - ``joints`` (n, 6) float64 radians, ``joints_scaled`` (n, 6) float32 in [0, 1];
  - ``self_collision``, ``env_collision`` (n,) bool (independent of the shelf);
  - ``env_clearance`` (n,) float32 m (saturated at scene.ENV_MARGIN);
  - ``shelf_collision`` (n, C) bool, ``clearance`` (n, C) float32 signed robot-shelf distance;
  - ``condition_index`` (C,) int64 grid indices of the training conditions (columns).
"""

from __future__ import annotations

import multiprocessing as mp
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from latentcgan.config import CollectParams
from latentcgan.errors import InputError
from latentcgan.files import load_npz, save_npz
from latentcgan.world.conditions import conditions
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER, Condition, Scene, scale_joints

#: The paper's colliding fractions (§Robot Information), printed beside ours.
PAPER_FRACTIONS = {"any": 0.43, "self_or_env": 0.37, "shelf": 0.09}


@dataclass(frozen=True)
class Dataset:
    """All shards concatenated (see the module docstring for the fields)."""

    joints: np.ndarray
    joints_scaled: np.ndarray
    self_collision: np.ndarray
    env_collision: np.ndarray
    env_clearance: np.ndarray
    shelf_collision: np.ndarray
    clearance: np.ndarray
    condition_index: np.ndarray

    @property
    def collision(self) -> np.ndarray:
        """(n, C) any-kind collision per posture and condition."""
        return (self.self_collision | self.env_collision)[:, None] | self.shelf_collision


def sample_postures(n: int, seed: int) -> np.ndarray:
    """(n, 6) uniform postures in the joint ranges, radians; deterministic per seed."""
    rng = np.random.default_rng(seed)
    return rng.uniform(JOINT_LOWER, JOINT_UPPER, size=(n, 6))


_worker_scene: Scene | None = None
_worker_conditions: list[Condition] = []


def _init_worker(conds: list[Condition]) -> None:
    global _worker_scene, _worker_conditions
    _worker_scene = Scene(conds[0])
    _worker_conditions = conds


def label_chunk(thetas: np.ndarray) -> dict[str, np.ndarray]:
    """Label postures (n, 6) for every condition given to the worker (runs in a worker)."""
    scene = _worker_scene
    n, c = len(thetas), len(_worker_conditions)
    shelf = np.empty((n, c), dtype=bool)
    clearance = np.empty((n, c), dtype=np.float32)
    first = None
    for col, cond in enumerate(_worker_conditions):
        scene.set_condition(cond)
        r = scene.check(thetas)
        shelf[:, col] = r.shelf_collision
        clearance[:, col] = r.clearance
        first = first or r
    return {
        "self_collision": first.self_collision,
        "env_collision": first.env_collision,
        "env_clearance": first.env_clearance.astype(np.float32),
        "shelf_collision": shelf,
        "clearance": clearance,
    }


def collect(params: CollectParams, out_dir: str | Path) -> dict:
    """Sample, label (in ``params.workers`` processes) and write shards; return the metrics.

    The shards' bytes depend only on the params (chunks are reassembled in order), not on the
    number of workers.
    """
    if params.n_postures < 1 or params.workers < 1 or params.shard_size < 1:
        raise InputError("collect.n_postures, collect.workers and collect.shard_size must be >= 1")
    train = conditions("train")
    conds = [g.condition for g in train]
    thetas = sample_postures(params.n_postures, params.seed)
    chunks = [thetas[i : i + params.chunk_size] for i in range(0, len(thetas), params.chunk_size)]
    start = time.perf_counter()
    parts: list[dict[str, np.ndarray]] = []
    bar = tqdm(total=len(thetas), desc="collect", unit="posture", smoothing=0.1)
    if params.workers == 1:
        _init_worker(conds)
        for chunk in chunks:
            parts.append(label_chunk(chunk))
            bar.update(len(chunk))
    else:
        ctx = mp.get_context("spawn")  # MuJoCo models are not fork-safe across threads
        with ctx.Pool(params.workers, initializer=_init_worker, initargs=(conds,)) as pool:
            for chunk, part in zip(chunks, pool.imap(label_chunk, chunks), strict=True):
                parts.append(part)
                bar.update(len(chunk))
    bar.close()
    elapsed = time.perf_counter() - start
    labels = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for old in out_dir.glob("shard_*.npz"):
        old.unlink()
    condition_index = np.array([g.index for g in train], dtype=np.int64)
    for s, lo in enumerate(range(0, len(thetas), params.shard_size)):
        hi = lo + params.shard_size
        save_npz(
            out_dir / f"shard_{s:03d}.npz",
            joints=thetas[lo:hi],
            joints_scaled=scale_joints(thetas[lo:hi]).astype(np.float32),
            condition_index=condition_index,
            **{k: v[lo:hi] for k, v in labels.items()},
        )
    return collect_metrics(labels, elapsed, len(conds))


def collect_metrics(labels: dict[str, np.ndarray], elapsed_s: float, n_conditions: int) -> dict:
    """Counts and colliding fractions over all (posture, training condition) pairs."""
    self_env = labels["self_collision"] | labels["env_collision"]
    shelf = labels["shelf_collision"]
    any_col = self_env[:, None] | shelf
    n = len(self_env)
    checks = n * n_conditions
    return {
        "postures": n,
        "conditions": n_conditions,
        "labels": checks,
        "fraction": {
            "any": float(any_col.mean()),
            "self_or_env": float(self_env.mean()),
            "self": float(labels["self_collision"].mean()),
            "env": float(labels["env_collision"].mean()),
            "shelf": float(shelf.mean()),
            "free": float(1.0 - any_col.mean()),
        },
        "paper_fraction": PAPER_FRACTIONS,
        "checks_per_second": float(checks / elapsed_s) if elapsed_s > 0 else None,
    }


def load_dataset(directory: str | Path) -> Dataset:
    """Concatenate the shards of ``directory``; clear error if none or one is unreadable."""
    directory = Path(directory)
    shards = sorted(directory.glob("shard_*.npz"))
    if not shards:
        raise InputError(f"{directory}: no shard_*.npz files (run `dvc repro collect`)")
    parts = [load_npz(p) for p in shards]
    try:
        merged = {
            k: np.concatenate([p[k] for p in parts]) for k in parts[0] if k != "condition_index"
        }
        return Dataset(condition_index=parts[0]["condition_index"], **merged)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{directory}: shards do not form a dataset ({exc})") from None
