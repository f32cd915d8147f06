"""DVC stage `evaluate@<variant>`: Table-1 metrics, episode log and Rerun sample of one model."""

import sys

import torch

from latentcgan.config import EvaluateParams, load_section, to_dict
from latentcgan.experiments.evaluation import (
    episode_records,
    evaluate_model,
    log_episodes,
    rerun_sample,
)
from latentcgan.files import load_npz, write_metrics
from latentcgan.learning.models import load_model
from latentcgan.recording.episode_recordings import record_episodes
from latentcgan.recording.episodes import episode_log_path
from latentcgan.world.conditions import SPLITS
from latentcgan.world.queries import load_queries
from latentcgan.world.scene import Scene

if __name__ == "__main__":
    (variant,) = sys.argv[1:]
    params = load_section("evaluate", EvaluateParams)
    torch.set_num_threads(params.threads)
    model = load_model(f"models/{variant}/model.pt")
    queries = load_queries("data/queries.npz")
    depth = load_npz("data/conditions.npz")["depth"]
    scene = Scene()
    metrics, episodes, wrong = evaluate_model(model, queries, depth, params, scene)
    metrics.update(variant=variant, model_step=model.step)
    write_metrics(f"metrics/evaluate/{variant}.json", metrics, ["seconds"])
    run = {"stage": "evaluate", "variant": variant, "model_step": model.step, "splits": SPLITS}
    log_episodes(
        episode_log_path("evaluate", variant),
        queries,
        episodes,
        wrong,
        {"run": run, "params": to_dict(params)},
    )
    test = [e for e in episodes if queries.split[e.query] == "test"] or episodes
    sample = rerun_sample(test, params.rerun_episodes)
    infos = [episode_records(queries, e, "matched")["/evaluate/query"] for e in sample]
    record_episodes(f"logs/rerun/evaluate_{variant}", "evaluate", scene, sample, infos, depth)
