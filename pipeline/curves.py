"""DVC stages `curves@<variant>` and `curves_joint`: Table 1's K columns of one model.

Writes metrics/curves/<name>.json (wall clock: metrics/timings/curves/<name>.json).
"""

import argparse
import sys

import torch
from tqdm import tqdm

from latentcgan.config import CurvesParams, EvaluateParams, load_section
from latentcgan.errors import InputError
from latentcgan.experiments.curves import JOINT_SPACE, evaluate_curves, load_planner
from latentcgan.files import load_npz, write_metrics
from latentcgan.world.queries import load_queries
from latentcgan.world.scene import Scene


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="pipeline/curves.py",
        description=(
            "Per test query of data/queries.npz, the first collision-free of the straight "
            "latent line and K - 1 latent quadratic Bezier curves (params.yaml `curves`; "
            "reconstruction threshold `evaluate.success_threshold`), and success at each K "
            "(also densely free: `evaluate.dense_max_step`) "
            "-> metrics/curves/<name>.json."
        ),
    )
    parser.add_argument(
        "name",
        help=f"a trained variant (models/<name>/model.pt), or {JOINT_SPACE} for the "
        "joint-space baseline (G = E = identity)",
    )
    args = parser.parse_args(argv)
    try:
        params = load_section("curves", CurvesParams)
        evaluate = load_section("evaluate", EvaluateParams)
        threshold, dense_step = evaluate.success_threshold, evaluate.dense_max_step
        torch.set_num_threads(params.threads)
        model = load_planner(args.name)
        queries = load_queries("data/queries.npz")
        depth = load_npz("data/conditions.npz")["depth"]
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    total = int((queries.split == "test").sum())
    with tqdm(total=total, desc=f"curves {args.name}", unit="query") as bar:
        metrics = evaluate_curves(
            model, queries, depth, params, threshold, Scene(), bar.update, dense_step
        )
    metrics.update(name=args.name, model_step=getattr(model, "step", None))
    write_metrics(f"metrics/curves/{args.name}.json", metrics, ["seconds"])


if __name__ == "__main__":
    main()
