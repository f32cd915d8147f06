"""DVC stage `export`: sample trajectories -> exports/*.mcap, logs/rerun/export/*.rrd,
exports/index.json, metrics/export.json."""

import torch

from latentcgan.config import ExportParams, PlanParams, TrajectoryParams, load_section
from latentcgan.experiments.sample_exports import EXPORT_WALL_CLOCK, export_samples
from latentcgan.files import write_metrics

if __name__ == "__main__":
    torch.set_num_threads(1)
    plan = load_section("plan", PlanParams)
    metrics = export_samples(
        load_section("export", ExportParams),
        plan,
        load_section("trajectory", TrajectoryParams),
        model_path=f"models/{plan.variant}/model.pt",
    )
    write_metrics("metrics/export.json", metrics, EXPORT_WALL_CLOCK)
