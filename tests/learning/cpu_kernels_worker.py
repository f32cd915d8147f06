"""One tiny training for tests/learning/test_cpu_kernels.py, run through the stages' interpreter.

``sh pipeline/python.sh tests/learning/cpu_kernels_worker.py OUT_DIR``: the real
``learning.train.train`` of ``full`` for a few steps, one thread, tiny networks that keep the
five depth-image convolutions (oneDNN, the kernels whose choice moved a training's bytes in
reports/cpu_determinism.md), on a synthetic labelled set (random postures, random labels, random
depth images; no MuJoCo labelling). Prints one JSON line: the md5 of the ``model.pt`` it wrote and
the CPU capability torch reports.
"""

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import torch

from latentcgan.config import ModelParams, TrainParams
from latentcgan.learning.train import train
from latentcgan.world.conditions import conditions
from latentcgan.world.dataset import Dataset, sample_postures
from latentcgan.world.scene import scale_joints

#: Narrow trunks; 8-channel convs (2 channels and 1 step already differ on this EPYC: margin).
MODEL = ModelParams(trunk=(16,) * 7, conv_channels=(8, 8, 8, 8, 8), obs_width=16)
PARAMS = TrainParams(
    steps=2,
    batch_size=32,
    conditions_per_batch=4,
    lr=1e-3,
    validate_every=2,
    validation_conditions=1,
    validation_samples=8,
    checkpoint_every=3,
    quality_conditions=0,
    threads=1,
)


def synthetic_dataset(n: int = 256, n_conditions: int = 4, seed: int = 0) -> Dataset:
    """``n`` random postures labelled at random for the first ``n_conditions`` training
    conditions (bytes of a training, not what it learns, are under test)."""
    rng = np.random.default_rng(seed)
    joints = sample_postures(n, seed)
    cols = np.array([g.index for g in conditions("train")[:n_conditions]], dtype=np.int64)
    return Dataset(
        joints=joints,
        joints_scaled=scale_joints(joints).astype(np.float32),
        self_collision=rng.random(n) < 0.1,
        env_collision=rng.random(n) < 0.1,
        env_clearance=rng.uniform(0.0, 0.15, n).astype(np.float32),
        shelf_collision=rng.random((n, n_conditions)) < 0.2,
        clearance=rng.uniform(-0.05, 0.15, (n, n_conditions)).astype(np.float32),
        condition_index=cols,
    )


if __name__ == "__main__":
    out = Path(sys.argv[1])
    depth = np.random.default_rng(1).random((495, 60, 80)).astype(np.float32)
    train(MODEL, PARAMS, "full", synthetic_dataset(), depth, out / "model.pt", None, out / "r.pt")
    md5 = hashlib.md5((out / "model.pt").read_bytes()).hexdigest()
    print(json.dumps({"md5": md5, "capability": torch.backends.cpu.get_cpu_capability()}))
