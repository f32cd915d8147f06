"""End to end at tiny size: `dvc repro` of the optimize and timing stages in a repo copy."""

from __future__ import annotations

import json
import subprocess
import sys

from conftest import BIN, run_in
from mcap.reader import make_reader

from latentcgan.experiments.timing_race import METHODS, PAIRS

# a tiny untrained model stands in for the train stage's checkpoint (E = identity, G a warp)
PLANT_MODEL = """
import torch
from latentcgan.config import ModelParams, PlanParams, load_section
from latentcgan.learning.models import build_model, save_model
m = build_model(ModelParams(trunk=(16,) * 7, conv_channels=(2,) * 5, obs_width=16, residual=True))
with torch.no_grad():
    m.encoder.out.weight.zero_(); m.encoder.out.bias.zero_(); m.generator.out.weight.mul_(10.0)
# the planning stages read models/<plan.variant>/model.pt
save_model(f"models/{load_section('plan', PlanParams).variant}/model.pt", m)
"""


def _messages(path) -> int:
    with open(path, "rb") as f:
        return make_reader(f).get_summary().statistics.message_count


def test_optimize_and_timing_stages(repo_copy):
    repo = repo_copy
    dvc = str(BIN / "dvc")
    run_in(repo, [dvc, "repro", "conditions", "queries"])
    subprocess.run([sys.executable, "-c", PLANT_MODEL], cwd=repo, check=True)
    run_in(repo, [dvc, "repro", "--single-item", "optimize"])
    run_in(repo, [dvc, "repro", "--single-item", "timing"])

    opt = json.loads((repo / "metrics/optimize.json").read_text())
    assert opt["queries"] == 6  # tiny: 2 test conditions x 3 queries
    assert set(opt["rows"]) >= {"none", "velocity", "acceleration", "jerk", "mix"}
    assert "collision_term" in opt and "machine" not in opt  # wall clock is kept apart:
    assert json.loads((repo / "metrics/timings/optimize.json").read_text())["machine"]
    table2 = (repo / "reports/table2.md").read_text()
    assert "1.16 ± 0.21" in table2 and "Mix of v, a, j" in table2
    assert (repo / "reports/figures/optimize_profiles.png").stat().st_size > 5_000
    curves = json.loads((repo / "plots/optimize/convergence.json").read_text())
    assert {"iteration", "objective", "relative_cost"} <= set(curves[0])
    # both forms (issue 22): the paper's rows beside ours, each verified (densely free)
    assert {"paper/velocity", "paper/jerk"} <= set(opt["rows"])
    for name, row in opt["rows"].items():
        if name != "none" and "+" not in name and "@" not in name:
            assert row["free_after"] == row["paths_run"] == opt["line_free"], name
    # every (target, query) path run: the lines, then each run's free or colliding lines
    runs = sum(row.get("paths_run", 0) for row in opt["rows"].values())
    assert _messages(repo / "logs/episodes/optimize.mcap") == 6 + runs

    tim = json.loads((repo / "metrics/timing.json").read_text())
    for pair in PAIRS:
        block = tim["pairs"][f"{pair[0]}-{pair[1]}"]
        for m in METHODS:
            assert {"success_rate", "time_ms", "length_m", "trials"} <= set(block[m])
            assert {"mean", "sd", "median"} <= set(block[m]["time_ms"])
    n = tim["queries"]
    assert n >= 1 and tim["trials_per_query"] == 2
    assert tim["overall"]["rrtconnect"]["trials"] == 2 * n
    assert tim["overall"]["ours"]["success_rate"] == 100.0  # CAG guarantees it
    assert {"encoder_s", "generator_s", "check_s"} <= set(tim["breakdown_ms"])
    assert "Xeon" in tim["machine"] or "thread" in tim["machine"]
    table3 = (repo / "reports/table3.md").read_text()
    assert "Ours (only CAG)" in table3 and "119.16 ± 2.54" in table3
    assert (repo / "reports/figures/timing_growth.png").stat().st_size > 5_000
    # 7 runs x trials x queries, RRT on the first trial only (timing.rrt_trials: 1)
    assert tim["overall"]["rrt"]["trials"] == n
    assert _messages(repo / "logs/episodes/timing.mcap") == 7 * 2 * n + n
    # issue 23: what the user gets, beside RRT-Connect's
    assert tim["overall"]["rrtconnect_solve"]["trials"] == 2 * n
    # TOPP-RA on the first trial: each timed, or a timing failure because the path itself is
    # not free between its 0.01 rad checks (time_parameterise stops at once; the race, unlike
    # solve_query, does not repair it); any other failure is a bug
    from latentcgan.recording.episodes import iter_episodes

    firsts = [
        ep["/timing/trial"]["detail"]
        for ep in iter_episodes(repo / "logs/episodes/timing.mcap")
        if "/timing/trial" in ep
        and ep["/timing/trial"]["method"] == "ours"
        and ep["/timing/trial"]["trial"] == 0
    ]
    failed = [d["timing_error"] for d in firsts if d.get("duration_s") is None]
    assert len(firsts) == n and tim["overall"]["ours"]["duration_s"]["n"] == n - len(failed)
    assert all("joint path itself is not free" in e for e in failed), failed
    assert tim["ratios_to_rrtconnect"]["ours"]["time_median"] > 0
    assert "What the user gets" in table3 and "RRT Connect, solve only" in table3
    # issue 12: K = 1 and K rows, the joint-space baseline, CAG never worse than RRT-Connect
    assert "Ours w/o CAG, K = 1" in table3 and "Joint-space curves, K = 4" in table3
    assert tim["candidates"] == 4 and tim["overall"]["joint_curves"]["trials"] == 2 * n
    assert tim["cag_vs_rrtconnect"]["ours_failed_rrtconnect_solved"] == 0
    assert tim["condition_features_ms"]["n"] >= 1
    for pair in tim["pairs"].values():
        assert "ours_over_rrtconnect_median" in pair
