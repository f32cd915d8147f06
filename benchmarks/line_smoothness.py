"""How smooth a model's straight latent lines are in joint space (issue 22, item 1).

Run: ``.venv/bin/python benchmarks/line_smoothness.py --model NAME=PATH [--model NAME=PATH ...]``
(default: the committed planning variant). For every test query of ``data/queries.npz``: the
straight latent line E(start) -> E(goal) of 200 waypoints through G, and its sum ||a||^2 and
sum ||j||^2 (radians per step, as Table 2), with the share of sum ||a||^2 that sits in the first
and last 10 waypoints (the lines' ends) and what is left after a Gaussian of sigma = 1 waypoint
(the jitter a smoothing removes). Every model on the same lines in one process; writes
``reports/line_smoothness.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d

from latentcgan.errors import InputError
from latentcgan.files import write_json, write_text
from latentcgan.hardware import machine_description
from latentcgan.learning.models import load_model
from latentcgan.planning.latent import cost_terms, latent_line

END = 10  # waypoints at each end counted as "the ends"


def line_paths(model, queries, depth_table, steps: int = 200) -> np.ndarray:
    """(Q, steps, 6) G of the straight latent lines of the queries (radians)."""
    out = np.empty((len(queries["start"]), steps, 6))
    for i, (start, goal, ci) in enumerate(
        zip(queries["start"], queries["goal"], queries["condition_index"], strict=True)
    ):
        depth = depth_table[ci]
        z = model.encode(np.stack([start, goal]), depth)
        out[i] = model.generate(latent_line(z[:1], z[1:], steps)[0], depth)
    return out


def smoothness(paths: np.ndarray) -> dict[str, float]:
    terms = cost_terms(paths)
    a2 = (np.diff(paths, 2, axis=1) ** 2).sum(axis=2)  # (Q, steps - 2)
    ends = (a2[:, :END].sum(1) + a2[:, -END:].sum(1)) / np.maximum(a2.sum(1), 1e-300)
    smooth = cost_terms(gaussian_filter1d(paths, 1.0, axis=1, mode="nearest"))
    row = {"lines": len(paths)}
    for key in ("v", "a", "j"):
        row[f"{key}_mean"] = float(terms[key].mean())
        row[f"{key}_median"] = float(np.median(terms[key]))
    row["a_ends_share_median"] = float(np.median(ends))
    row["a_after_gaussian_median"] = float(np.median(smooth["a"]))
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--model",
        action="append",
        metavar="NAME=PATH",
        help="a model to measure (repeatable; default: committed=models/flow_pathdistill)",
    )
    ap.add_argument("--out", default="reports/line_smoothness")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    specs = args.model or ["committed=models/flow_pathdistill/model.pt"]
    models = {}
    for spec in specs:
        if "=" not in spec:
            raise InputError(f"--model {spec!r}: expected NAME=PATH")
        name, path = spec.split("=", 1)
        models[name] = load_model(path)
    q = np.load("data/queries.npz")
    test = q["split"] == "test"
    queries = {k: q[k][test] for k in ("start", "goal", "condition_index")}
    depth = np.load("data/conditions.npz")["depth"]
    rows = {name: smoothness(line_paths(m, queries, depth)) for name, m in models.items()}
    lines = [
        "# Smoothness of the straight latent lines (issue 22)",
        "",
        f"`benchmarks/line_smoothness.py` on the {int(test.sum())} test queries (200 waypoints, "
        "radians per step as Table 2). *ends*: share of a line's sum ||a||^2 in its first and "
        f"last {END} waypoints; *after Gaussian*: sum ||a||^2 after a Gaussian of sigma = 1 "
        f"waypoint. Machine: {machine_description(1)}.",
        "",
        "| model | sum v² mean (median) | sum a² mean (median) | sum j² mean (median) "
        "| a² at the ends, median | sum a² after Gaussian, median |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        lines.append(
            f"| {name} | {r['v_mean']:.3f} ({r['v_median']:.3f}) | {r['a_mean']:.4f} "
            f"({r['a_median']:.4f}) | {r['j_mean']:.4f} ({r['j_median']:.4f}) | "
            f"{100 * r['a_ends_share_median']:.0f} % | {r['a_after_gaussian_median']:.5f} |"
        )
    out = Path(args.out)
    write_json(out.with_suffix(".json"), {"machine": machine_description(1), "rows": rows})
    write_text(out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
