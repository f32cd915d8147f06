"""Issue 7: the whole pipeline at tiny size, as `make repro PROFILE=tiny` runs it, and the
report it produces; issue 25: in its own workspace, the checkout left as it was."""

import hashlib
import subprocess
from pathlib import Path

import pytest
import yaml
from conftest import BIN, copy_repo, run_in

# `make test` runs the suite on two pytest-xdist workers (--dist loadgroup): the group keeps both
# tests, and so the one expensive module fixture, on one worker, and as the largest work unit it
# is handed out first, while the other worker takes the rest of the suite
pytestmark = pytest.mark.xdist_group("tiny_pipeline")

FIGURES = ("scene", "training", "table1_success", "table2_changes", "table3_times", "trajectory")

#: What a profile run must leave byte for byte as it was in the checkout (and git status clean).
SHIPPED = ("models", "reports", "metrics", "plots", "dvc.lock", "params.yaml")


def _shipped(repo: Path) -> dict[str, str]:
    files = [repo / p for p in SHIPPED if (repo / p).is_file()]
    files += [f for p in SHIPPED if (repo / p).is_dir() for f in sorted((repo / p).rglob("*"))]
    return {
        str(f.relative_to(repo)): hashlib.md5(f.read_bytes()).hexdigest()
        for f in files
        if f.is_file()
    }


@pytest.fixture(scope="module")
def profile_run(tmp_path_factory):
    """`make repro PROFILE=tiny` in a copy of the repository with its default params.yaml:
    (the copy, its shipped files' md5 before, make's output)."""
    repo = copy_repo(tmp_path_factory.mktemp("make") / "repo", profile=None)
    before = _shipped(repo)
    assert len(before) > 20 and "models/full/model.pt" in before
    venv = BIN.parent  # this venv, already installed: make must not reinstall it
    make = ["make", "-o", f"{BIN}/.installed", "-o", "system-packages", "repro"]
    out = run_in(repo, [*make, "PROFILE=tiny", f"VENV={venv}"], timeout=1500).stdout
    return repo, before, out


def test_make_repro_profile_leaves_the_checkout_unchanged(profile_run):
    repo, before, out = profile_run
    assert _shipped(repo) == before  # models/, reports/, metrics/, dvc.lock, params.yaml
    git = subprocess.run(
        ["git", "status", "--porcelain"], cwd=repo, capture_output=True, text=True, check=True
    )
    assert git.stdout == "", git.stdout  # and every other tracked file
    ws = repo / ".profiles/tiny"
    assert "steps: 12" in (ws / "params.yaml").read_text()  # the profile, applied there
    assert "report:  .profiles/tiny/reports/REPORT.md" in out, out[-3000:]  # printed at the end
    assert (ws / "models/full/model.pt").read_bytes() != (
        repo / "models/full/model.pt"
    ).read_bytes()


def test_whole_tiny_pipeline_and_report(profile_run):
    # what `make repro` ran: upstream, the train stages two at a time, then the other stages
    # two at a time in dependency order (each recorded by `dvc commit`), then `dvc repro`; the
    # forced sequential rerun at the end checks that they wrote the bytes `dvc repro` writes
    repo, _, out = profile_run
    repo_copy = repo / ".profiles/tiny"
    assert "stale train stage(s)" in out and "FAILED" not in out, out
    assert "parallel_stages: " in out and "with those downstream" in out, out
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
