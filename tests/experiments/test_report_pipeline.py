"""Issue 7: the whole pipeline at tiny size through `dvc repro`, and the report it produces."""

import subprocess

from conftest import BIN, run_in

FIGURES = ("scene", "training", "table1_success", "table2_changes", "table3_times", "trajectory")


def test_whole_tiny_pipeline_and_report(repo_copy):
    run_in(repo_copy, [str(BIN / "dvc"), "repro"], timeout=1500)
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
    for paper_value in ("72.7 (85.3)", "70.9 (89.4)", "1.16", "126.79"):
        assert paper_value in report, paper_value
    for name in FIGURES:
        png = repo_copy / "reports/figures" / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert f"figures/{name}.png" in report
    # everything is up to date right after the run
    status = run_in(repo_copy, [str(BIN / "dvc"), "status"]).stdout
    assert "up to date" in status, status
    dry = subprocess.run(
        [str(BIN / "dvc"), "repro", "--dry"], cwd=repo_copy, capture_output=True, text=True
    )
    assert "Running stage" not in dry.stdout, dry.stdout
