"""DVC stage `optimize`: Table 2 (latent optimisation on the test queries) and its plots."""

import numpy as np

from latentcgan.config import OptimizeParams
from latentcgan.experiments.optimization import (
    OPTIMIZE_WALL_CLOCK,
    history_rows,
    log_paths,
    plot_profiles,
    run_optimize,
    summarize,
    table2_markdown,
)
from latentcgan.experiments.stage_inputs import load_stage_inputs
from latentcgan.files import write_json, write_metrics, write_text
from latentcgan.hardware import machine_description
from latentcgan.recording.episodes import episode_log_path

if __name__ == "__main__":
    run = load_stage_inputs("optimize", "optimize", OptimizeParams)
    params, model = run.params, run.model
    rows = np.flatnonzero(run.queries.split == "test")[: params.max_queries]
    test = run.queries.select(rows)
    sets = run_optimize(model, run.scene, test, run.depth, params)
    machine = machine_description(params.threads)
    metrics = summarize(sets, params)
    metrics.update(machine=machine, variant=run.variant, model_step=model.step)
    write_metrics("metrics/optimize.json", metrics, OPTIMIZE_WALL_CLOCK)
    write_text("reports/table2.md", table2_markdown(metrics, params))
    write_json("plots/optimize/convergence.json", history_rows(sets))
    line = sets[0]
    example = int(np.flatnonzero(line.free)[0]) if line.free.any() else 0
    plot_profiles("reports/figures/optimize_profiles.png", sets, example)
    log_paths(episode_log_path("optimize"), sets, rows, test, run.episode_header())
