"""DVC stage `optimize`: Table 2 (latent optimisation on the test queries) and its plots."""

import numpy as np
import torch

from latentcgan.config import OptimizeParams, load_section, to_dict
from latentcgan.episodes import episode_log_path
from latentcgan.files import load_npz, write_json, write_text
from latentcgan.models import load_model
from latentcgan.queries import load_queries
from latentcgan.scene import Scene
from latentcgan.table2 import (
    history_rows,
    log_paths,
    plot_profiles,
    run_optimize,
    summarize,
    table2_markdown,
)
from latentcgan.table3 import machine_description

if __name__ == "__main__":
    params = load_section("optimize", OptimizeParams)
    torch.set_num_threads(params.threads)
    model = load_model(f"models/{params.variant}/model.pt")
    queries = load_queries("data/queries.npz")
    rows = np.flatnonzero(queries.split == "test")[: params.max_queries]
    test = queries.select(rows)
    depth = load_npz("data/conditions.npz")["depth"]
    sets = run_optimize(model, Scene(), test, depth, params)
    machine = machine_description(params.threads)
    metrics = summarize(sets, params)
    metrics.update(machine=machine, variant=params.variant, model_step=model.step)
    write_json("metrics/optimize.json", metrics)
    write_text("reports/table2.md", table2_markdown(metrics, params, machine))
    write_json("plots/optimize/convergence.json", history_rows(sets))
    line = sets[0]
    example = int(np.flatnonzero(line.free)[0]) if line.free.any() else 0
    plot_profiles("reports/figures/optimize_profiles.png", sets, example)
    run = {"stage": "optimize", "variant": params.variant, "model_step": model.step}
    log_paths(
        episode_log_path("optimize"), sets, rows, test, {"run": run, "params": to_dict(params)}
    )
