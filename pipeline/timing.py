"""DVC stage `timing`: Table 3 (ours vs OMPL RRT / RRT-Connect) and the cost-growth plot."""

from latentcgan.config import PlanParams, TimingParams, TrajectoryParams, load_section
from latentcgan.experiments.stage_inputs import load_stage_inputs
from latentcgan.experiments.timing_race import (
    condition_feature_stats,
    growth_rows,
    growth_slopes,
    log_trials,
    plot_growth,
    run_timing,
    select_queries,
    summarize,
    table3_markdown,
)
from latentcgan.files import write_json, write_text
from latentcgan.hardware import machine_description
from latentcgan.recording.episodes import episode_log_path

if __name__ == "__main__":
    run = load_stage_inputs("timing", "timing", TimingParams)
    params, model, queries = run.params, run.model, run.queries
    rows = select_queries(queries, params.queries_per_pair)
    plan = load_section("plan", PlanParams)
    trajectory = load_section("trajectory", TrajectoryParams)
    trials, features_s = run_timing(
        model, run.scene, queries, run.depth, rows, params, plan, trajectory
    )
    machine = machine_description(params.threads)
    metrics = summarize(trials, queries, params)
    growth = growth_rows(trials)
    device = str(next(model.generator.parameters()).device)
    metrics.update(
        machine=machine,
        device=device,
        growth_slopes=growth_slopes(growth),
        variant=run.variant,
        condition_features_ms=condition_feature_stats(features_s),
    )
    write_json("metrics/timing.json", metrics)
    write_json("plots/timing/growth.json", growth)
    write_text("reports/table3.md", table3_markdown(metrics, params, machine))
    plot_growth("reports/figures/timing_growth.png", growth, machine)
    log_trials(episode_log_path("timing"), trials, queries, run.episode_header())
