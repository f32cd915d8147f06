"""Cost per export: TOPP-RA timing, sample verification and MCAP bytes per trajectory.

Run: ``python benchmarks/export_cost.py [--paths 6] [--baseline-commit 6b75fc8]``. The same joint
paths (RRT-Connect, 1 cm clearance, condition 0.65,0,0.55) are timed by this checkout and by the
baseline commit's code (``git archive`` of its ``src/`` into a temporary folder, run in a child
process right after, same machine, same paths): ``time_parameterise`` (TOPP-RA with its internal
sample checks), ``verify`` (what ``export_bytes`` re-runs before writing) and ``mcap_bytes``
(the same five topics: /robot_description, /shelf, /planned_trajectory, /joint_states, /tf).
Best of ``--repeats`` per figure. Writes ``reports/export_cost.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time
import numpy as np
from latentcgan.config import TrajectoryParams
from latentcgan.motion.trajectory import time_parameterise, verify
from latentcgan.recording.trajectory_mcap import ExportInfo, mcap_bytes
from latentcgan.world.scene import Condition, Scene

paths = np.load(sys.argv[1])
repeats = int(sys.argv[2])
scene = Scene(Condition(0.65, 0.0, 0.55))
params = TrajectoryParams()
info = ExportInfo("rrtconnect")
import toppra  # noqa: F401
rows = []
for k in range(paths["n"]):
    path = paths[f"p{k}"]
    best = {"toppra_s": 1e9, "verify_s": 1e9, "mcap_s": 1e9}
    for _ in range(repeats):
        t0 = time.perf_counter()
        traj = time_parameterise(scene, path, params)
        t1 = time.perf_counter()
        problems = verify(scene, traj, traj.position[0], traj.position[-1], params)
        t2 = time.perf_counter()
        data = mcap_bytes(scene, traj, info)
        t3 = time.perf_counter()
        assert not problems, problems
        for key, v in (("toppra_s", t1 - t0), ("verify_s", t2 - t1), ("mcap_s", t3 - t2)):
            best[key] = min(best[key], v)
    rows.append({**best, "duration_s": traj.duration, "samples": len(traj.time),
                 "bytes": len(data), "refinements": traj.refinements})
print(json.dumps(rows))
"""


def run_child(src: Path, paths_file: Path, repeats: int) -> list[dict]:
    env = {"PYTHONPATH": str(src), "PATH": str(Path(sys.executable).parent), "HOME": "/tmp"}
    env["DVC_NO_ANALYTICS"] = "1"
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(paths_file), str(repeats)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paths", type=int, default=6)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--baseline-commit", default="6b75fc8")
    parser.add_argument("--out", default="reports/export_cost.md")
    parser.add_argument("--note", default="", help="what else ran on the machine")
    args = parser.parse_args()

    from latentcgan.files import write_json, write_text
    from latentcgan.planning.repair import plan_ompl
    from latentcgan.world.regions import sample_region_postures
    from latentcgan.world.scene import Condition, Scene

    scene = Scene(Condition(0.65, 0.0, 0.55)).with_clearance(0.01)
    pairs = [["bottom", "upper"], ["left", "right"], ["upper", "left"], ["right", "bottom"]]
    paths = []
    seed = 0
    while len(paths) < args.paths:
        regions = pairs[seed % len(pairs)]
        start, goal = sample_region_postures(scene, regions, np.random.default_rng(seed))
        result = plan_ompl(scene, start, goal, "rrtconnect", 10.0, seed)
        if result.path is not None:
            paths.append(result.path)
        seed += 1
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        paths_file = tmp / "paths.npz"
        np.savez(paths_file, n=len(paths), **{f"p{k}": p for k, p in enumerate(paths)})
        archive = subprocess.run(
            ["git", "-C", str(REPO), "archive", args.baseline_commit, "src"],
            capture_output=True,
            check=True,
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(tmp)], input=archive, check=True)
        current = run_child(REPO / "src", paths_file, args.repeats)
        baseline = run_child(tmp / "src", paths_file, args.repeats)

    def per5(rows, key):  # seconds per 5 s of trajectory, median over paths
        return float(np.median([r[key] * 5.0 / r["duration_s"] for r in rows]))

    keys = ("toppra_s", "verify_s", "mcap_s")
    summary = {}
    for name, rows in (("baseline", baseline), ("current", current)):
        summary[name] = {k: per5(rows, k) for k in keys}
        summary[name]["total_s"] = float(
            np.median([sum(r[k] for k in keys) * 5.0 / r["duration_s"] for r in rows])
        )
        summary[name]["bytes_per_5s"] = per5(rows, "bytes")
    ratios = {k: summary["current"][k] / summary["baseline"][k] for k in (*keys, "total_s")}
    doc = {
        "about": "benchmarks/export_cost.py (see its docstring)",
        "machine": f"{platform.machine()}, {platform.processor() or platform.system()}",
        "note": args.note,
        "baseline_commit": args.baseline_commit,
        "per_5s_trajectory_median": summary,
        "ratio_current_to_baseline": ratios,
        "baseline": baseline,
        "current": current,
    }
    out = Path(args.out)
    write_json(out.with_suffix(".json"), doc)
    lines = [
        "# Cost per export",
        "",
        f"`benchmarks/export_cost.py --paths {args.paths} --repeats {args.repeats}`: the same "
        f"{len(paths)} RRT-Connect paths (1 cm clearance) timed, verified and written as MCAP by "
        f"this checkout and by commit {args.baseline_commit} (child processes, one after the "
        f"other, best of {args.repeats}); seconds scaled to a 5 s trajectory at 500 Hz, median "
        f"over the paths. Machine: {doc['machine']}. {args.note}",
        "",
        "| per 5 s trajectory | baseline | current | current / baseline |",
        "|---|---:|---:|---:|",
    ]
    labels = {
        "toppra_s": "TOPP-RA + its sample checks (ms)",
        "verify_s": "verify before export (ms)",
        "mcap_s": "MCAP bytes (ms)",
        "total_s": "total (ms)",
    }
    for key, label in labels.items():
        b, c = summary["baseline"][key], summary["current"][key]
        lines.append(f"| {label} | {b * 1e3:.0f} | {c * 1e3:.0f} | {c / b:.2f} |")
    b, c = summary["baseline"]["bytes_per_5s"], summary["current"]["bytes_per_5s"]
    lines.append(f"| MCAP size (kB) | {b / 1e3:.0f} | {c / 1e3:.0f} | {c / b:.2f} |")
    write_text(out, "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
