"""Splitting a stage's metrics into deterministic and wall-clock files (issue 10)."""

import json

from latentcgan.files import split_wall_clock, write_metrics


def test_split_moves_the_listed_keys_and_keeps_their_nesting():
    metrics = {
        "export/planning_ms_mean": 12.5,
        "export/trajectories": 3,
        "rows": {"mix": {"seconds": 2.0, "paths": 4}, "none": {"paths": 5}},
        "machine": "cpu",
    }
    rest, timings = split_wall_clock(
        metrics, ["export/planning_ms_mean", "rows.*.seconds", "machine", "absent"]
    )
    assert rest == {"export/trajectories": 3, "rows": {"mix": {"paths": 4}, "none": {"paths": 5}}}
    assert timings == {
        "export/planning_ms_mean": 12.5,
        "rows": {"mix": {"seconds": 2.0}},
        "machine": "cpu",
    }
    assert metrics["machine"] == "cpu"  # the input is left alone


def test_write_metrics_writes_both_files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_metrics("metrics/train/full.json", {"steps": 8, "seconds": 1.5}, ["seconds"])
    assert json.loads((tmp_path / "metrics/train/full.json").read_text()) == {"steps": 8}
    assert json.loads((tmp_path / "metrics/timings/train/full.json").read_text()) == {
        "seconds": 1.5
    }
