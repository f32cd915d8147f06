"""Issue 24: how much of the training queries can path distillation cover, by number of curves?

Run: ``.venv/bin/python benchmarks/target_coverage.py [--conditions 24] [--rounds 3]
[--candidates 1 64 128 256] [--out reports/target_coverage.md]``.

The flow variant is pulled towards one target curve per training query (``path_targets``: the
greedy cover of each region pair's shared quadratic Bézier candidates, ``controls: shared``);
a query without a free candidate gets no target, so the share of queries with a target bounds
what the distillation can teach. The committed targets cover 55.9 % of 7,452 queries
(metrics/path_targets.json). Hypothesis: the cover is limited by the number of candidate
controls (64), so more of them raise it. Per ``--candidates`` value: the real
``planning.bezier.distillation_targets`` under ``params.yaml``'s ``path_targets`` with only
``candidates`` changed, on the first ``--conditions`` training conditions and ``--rounds``
rounds (the same queries for every value); the share of queries with a target and the wall time.
Writes the table to ``--out`` (markdown) and its JSON beside it.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from latentcgan.config import PathTargetsParams, load_section
from latentcgan.files import write_json, write_text
from latentcgan.hardware import machine_description
from latentcgan.planning.bezier import distillation_targets


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--conditions", type=int, default=24, help="first n training conditions")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of queries (params: 9)")
    ap.add_argument("--candidates", type=int, nargs="+", default=[1, 64, 128, 256])
    ap.add_argument("--out", default="reports/target_coverage.md")
    ap.add_argument("--note", default="", help="what else ran on the machine")
    args = ap.parse_args()
    if args.conditions < 1 or args.rounds < 1 or min(args.candidates) < 1:
        ap.error("--conditions, --rounds and every --candidates value must be >= 1")
    base = load_section("path_targets", PathTargetsParams)
    rows = []
    for c in args.candidates:
        params = dataclasses.replace(
            base, candidates=c, max_conditions=args.conditions, rounds=args.rounds
        )
        t0 = time.perf_counter()
        _, metrics = distillation_targets(params)
        seconds = time.perf_counter() - t0
        rows.append({"candidates": c, "seconds": seconds, **metrics})
        print(
            f"candidates {c}: {metrics['found_pct']:.1f} % of {metrics['queries']} queries, "
            f"{seconds:.0f} s",
            flush=True,
        )
    out = Path(args.out)
    doc = {
        "machine": machine_description(1),
        "note": args.note,
        "conditions": args.conditions,
        "rounds": args.rounds,
        "controls": base.controls,
        "rows": rows,
    }
    write_json(out.with_suffix(".json"), doc)
    lines = [
        "# Path-distillation targets: coverage by number of candidate curves (issue 24)",
        "",
        f"`benchmarks/target_coverage.py --conditions {args.conditions} --rounds {args.rounds} "
        f"--candidates {' '.join(map(str, args.candidates))}`: the `path_targets` stage's "
        f"`distillation_targets` (`controls: {base.controls}`, the other keys as in params.yaml) "
        f"on the first {args.conditions} training conditions, {args.rounds} rounds. Machine: "
        f"{doc['machine']}. {args.note}",
        "",
        "| candidates | queries | with a target | share % | wall s |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['candidates']} | {r['queries']} | {r['targets']} | {r['found_pct']:.1f} | "
            f"{r['seconds']:.0f} |"
        )
    write_text(out, "\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
