"""One rank of the 2-process test (tests/learning/test_distributed.py), started by torchrun.

``python -m torch.distributed.run --standalone --nproc_per_node 2 ddp_worker.py JOB.json``:
trains ``variant`` with the job's params on its dataset (``stop_after`` makes it an interrupted
run), then every rank saves its networks' parameters and buffers to ``<out>/rank<r>.pt`` so the
test can compare the replicas.
"""

import json
import sys
from pathlib import Path

import numpy as np
import torch

from latentcgan.config import ModelParams, TrainParams, from_mapping
from latentcgan.learning import distributed
from latentcgan.learning import train as T
from latentcgan.world.dataset import load_dataset

if __name__ == "__main__":
    job = json.loads(Path(sys.argv[1]).read_text())
    out = Path(job["out"])
    captured = {}
    prepare = distributed.prepare

    def capture(modules, optimisers, ctx):
        captured.update(modules=modules, ctx=ctx)
        prepare(modules, optimisers, ctx)

    distributed.prepare = capture  # the live networks of this rank, for the replica check
    result = T.train(
        from_mapping(ModelParams, "model", job["model"]),
        from_mapping(TrainParams, "train", job["train"]),
        job["variant"],
        load_dataset(job["dataset"]),
        np.load(job["depth"]),
        out / "model.pt",
        out / "live",
        out / "resume.pt",
        stop_after=job.get("stop_after"),
    )
    ctx = captured["ctx"]
    state = {
        f"{name}.{k}": v.detach().cpu()
        for name, mod in captured["modules"].items()
        for k, v in mod.state_dict().items()
    }
    torch.save(
        {"world_size": ctx.world_size, "result": result, "state": state}, out / f"rank{ctx.rank}.pt"
    )
