"""Issue 7: the whole pipeline at tiny size through `dvc repro`, and the report it produces."""

import hashlib
import subprocess
from pathlib import Path

import yaml
from conftest import BIN, run_in

FIGURES = ("scene", "training", "table1_success", "table2_changes", "table3_times", "trajectory")


def test_whole_tiny_pipeline_and_report(repo_copy):
    # as `make repro` runs it: upstream, the train stages two at a time (recorded by
    # `dvc commit`), then the rest; the forced sequential rerun at the end checks that the
    # parallel trainings wrote the same bytes as `dvc repro` does
    dvc = str(BIN / "dvc")
    run_in(repo_copy, [dvc, "repro", "conditions", "collect", "path_targets"], timeout=1500)
    out = run_in(
        repo_copy,
        [str(BIN / "python"), "-m", "latentcgan.experiments.parallel_train", "--jobs", "2"],
        timeout=1500,
    ).stdout
    assert "stale train stage(s)" in out and "FAILED" not in out, out
    status = run_in(repo_copy, [dvc, "status", "train"]).stdout
    assert "up to date" in status, status  # dvc.lock records the parallel runs
    run_in(repo_copy, [dvc, "repro"], timeout=1500)
    report = (repo_copy / "reports/REPORT.md").read_text()
    for heading in (
        "## Data (`collect`)",
        "## Training",
        "## Table 1",
        "### Wrong condition",
        "## Table 2",
        "## Table 3",
        "## Timed trajectories",
    ):
        assert heading in report, heading
    # the paper's numbers sit beside ours
    for paper_value in ("72.7 (85.3)", "70.9 (89.4)", "1.16"):
        assert paper_value in report, paper_value
    timings = (repo_copy / "reports/timings.md").read_text()
    assert "126.79" in timings and "Ours (only CAG)" in timings and "| collect |" in timings
    assert "126.79" not in report and "minutes" not in report
    for name in FIGURES:
        png = repo_copy / "reports/figures" / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        # wall-clock figures are shown in timings.md, the others in REPORT.md
        assert f"figures/{name}.png" in (timings if name == "table3_times" else report)
    assert "figures/timing_growth.png" in timings
    for key in ("toppra_ms_mean", "planning_ms_mean", "steps_per_second", "seconds"):
        assert key not in report, key
    # everything is up to date right after the run
    status = run_in(repo_copy, [str(BIN / "dvc"), "status"]).stdout
    assert "up to date" in status, status
    dry = subprocess.run(
        [str(BIN / "dvc"), "repro", "--dry"], cwd=repo_copy, capture_output=True, text=True
    )
    assert "Running stage" not in dry.stdout, dry.stdout
    _check_repeated_run_changes_only_wall_clock_files(repo_copy)


#: What may differ between two runs on the same inputs: the wall-clock files (issue 10).
WALL_CLOCK = (
    "metrics/timings/",
    "metrics/timing.json",
    "reports/timings.md",
    "reports/table3.md",
    "reports/figures/table3_times.png",
    "reports/figures/timing_growth.png",
    "plots/timing/",
    "logs/episodes/timing.mcap",
)


def _snapshot(repo: Path) -> dict[str, str]:
    """md5 of every result file a run writes (tracked in git or by DVC), and of each stage's
    outputs as dvc.lock records them."""
    files = {}
    for top in ("metrics", "reports", "plots", "exports", "logs", "models", "data"):
        for f in sorted((repo / top).rglob("*")):
            # .rrd files carry rerun-sdk's clock-based ids (not outputs of DVC, see dvc.yaml)
            if f.is_file() and "checkpoints" not in f.parts and f.suffix != ".rrd":
                files[str(f.relative_to(repo))] = hashlib.md5(f.read_bytes()).hexdigest()
    lock = yaml.safe_load((repo / "dvc.lock").read_text())
    for stage, entry in lock["stages"].items():
        for out in entry.get("outs", []):
            files[f"dvc.lock:{stage}:{out['path']}"] = out.get("md5", "")
    return files


def _is_wall_clock(name: str) -> bool:
    return any(name.split(":")[-1].startswith(w) for w in WALL_CLOCK)


def _check_repeated_run_changes_only_wall_clock_files(repo_copy: Path) -> None:
    """Issue 10: every stage rerun from scratch on the same inputs rewrites the same bytes,
    except the files that hold wall-clock figures."""
    dvc = str(BIN / "dvc")
    first = _snapshot(repo_copy)
    run_in(repo_copy, [dvc, "repro", "--force"], timeout=1500)
    second = _snapshot(repo_copy)
    assert set(first) == set(second)
    changed = sorted(k for k in first if first[k] != second[k])
    unexpected = [k for k in changed if not _is_wall_clock(k)]
    assert unexpected == [], unexpected
    # the check can fail: the timing files themselves do change between runs
    assert any(_is_wall_clock(k) for k in changed)
