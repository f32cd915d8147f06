"""DVC stage `train@<variant>`: models/<variant>/model.pt, logs/train/<variant>/, metrics/train/.

One process, or data-parallel under `torchrun --nproc_per_node N pipeline/train.py <variant>`
(learning/distributed.py); only rank 0 writes.
"""

import sys
from pathlib import Path

from latentcgan.config import ModelParams, TrainParams, load_section, load_variants
from latentcgan.files import load_npz, write_metrics
from latentcgan.learning.distributed import is_main_process
from latentcgan.learning.train import train
from latentcgan.motion.selection import candidate_success
from latentcgan.world.dataset import load_dataset

TARGETS = "data/path_targets.npz"

if __name__ == "__main__":
    variant = sys.argv[1]
    metrics = train(
        load_section("model", ModelParams),
        load_section("train", TrainParams),
        variant,
        load_dataset("data/dataset"),
        load_npz("data/conditions.npz")["depth"],
        out_model=f"models/{variant}/model.pt",
        log_dir=f"logs/train/{variant}",
        checkpoint=f"checkpoints/{variant}/resume.pt",
        # only the path-distillation variants use the targets (train.lambda_path > 0; train()
        # says so when they are missing); the others do not depend on that stage in dvc.yaml,
        # so `dvc repro train` may run them before it
        path_targets=load_npz(TARGETS) if Path(TARGETS).exists() else None,
        extensions=load_variants(),
        candidate_score=candidate_success,  # train.select_metric: candidates
    )
    if is_main_process():
        write_metrics(f"metrics/train/{variant}.json", metrics, ["seconds", "steps_per_second"])
