"""DVC stage `timing`: Table 3 (ours vs OMPL RRT / RRT-Connect) and the cost-growth plot."""

import torch

from latentcgan.config import TimingParams, load_section, to_dict
from latentcgan.episodes import episode_log_path
from latentcgan.files import load_npz, write_json, write_text
from latentcgan.models import load_model
from latentcgan.queries import load_queries
from latentcgan.scene import Scene
from latentcgan.table3 import (
    growth_rows,
    growth_slopes,
    log_trials,
    machine_description,
    plot_growth,
    run_timing,
    select_queries,
    summarize,
    table3_markdown,
)

if __name__ == "__main__":
    params = load_section("timing", TimingParams)
    torch.set_num_threads(params.threads)
    model = load_model(f"models/{params.variant}/model.pt")
    queries = load_queries("data/queries.npz")
    depth = load_npz("data/conditions.npz")["depth"]
    rows = select_queries(queries, params.queries_per_pair)
    trials = run_timing(model, Scene(), queries, depth, rows, params)
    machine = machine_description(params.threads)
    metrics = summarize(trials, queries, params)
    growth = growth_rows(trials)
    device = str(next(model.generator.parameters()).device)
    metrics.update(
        machine=machine, device=device, growth_slopes=growth_slopes(growth), variant=params.variant
    )
    write_json("metrics/timing.json", metrics)
    write_json("plots/timing/growth.json", growth)
    write_text("reports/table3.md", table3_markdown(metrics, params, machine))
    plot_growth("reports/figures/timing_growth.png", growth, machine)
    run = {"stage": "timing", "variant": params.variant, "model_step": model.step}
    log_trials(episode_log_path("timing"), trials, queries, {"run": run, "params": to_dict(params)})
