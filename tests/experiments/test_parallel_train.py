"""make repro's parallel train step: which stages, in which order, and its input errors (the
tiny pipeline test, tests/experiments/test_report_pipeline.py, runs it for real)."""

import pytest

from latentcgan.errors import InputError
from latentcgan.experiments import parallel_train


def test_the_train_variants_come_from_dvc_yaml(tmp_path):
    f = tmp_path / "dvc.yaml"
    f.write_text("stages:\n  train:\n    foreach: [full, no_map]\n    do: {cmd: x}\n")
    assert parallel_train.train_variants(f) == ["full", "no_map"]
    f.write_text("stages:\n  other: {cmd: x}\n")
    with pytest.raises(InputError, match="foreach"):
        parallel_train.train_variants(f)
    assert "flow_pathdistill" in parallel_train.train_variants()  # the repository's own


def test_longest_first_the_flow_variant_before_the_ablations():
    costs = parallel_train.costs(parallel_train.train_variants())
    assert costs["flow_pathdistill"] > costs["full"] >= costs["no_map"]


def test_bad_jobs_is_refused(capsys):
    assert parallel_train.main(["--jobs", "0"]) == 2
    assert "--jobs: expected >= 1, got 0" in capsys.readouterr().err
