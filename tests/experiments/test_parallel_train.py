"""make repro's parallel train step: which stages, in which order, and its input errors (the
tiny pipeline test, tests/experiments/test_report_pipeline.py, runs it for real)."""

import shutil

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


def test_longest_first_full_then_the_flow_variant_then_the_ablations():
    # default profile: full 20,000 two-trunk steps; flow_pathdistill 6,000 flow steps (~1.65x
    # the cost each); no_map and no_col 6,000 two-trunk steps
    costs = parallel_train.costs(parallel_train.train_variants())
    assert costs["full"] > costs["flow_pathdistill"] > costs["no_map"] == costs["no_col"]


def test_bad_jobs_is_refused(capsys):
    assert parallel_train.main(["--jobs", "0"]) == 2
    assert "--jobs: expected >= 1, got 0" in capsys.readouterr().err


@pytest.mark.parametrize("profile", ["tiny", "quick"])
def test_a_smaller_profile_shrinks_every_variant(profile, tmp_path):
    """A variant's own `steps` (variants.flow_pathdistill.steps) is not scaled by a profile's
    train.steps: each profile must set it too, or the tiny test pipeline trains 6,000 steps."""
    from latentcgan.config import TrainParams, apply_profile, load_section, load_variants
    from latentcgan.learning.train import variant_params

    params = tmp_path / "params.yaml"
    shutil.copy("params.yaml", params)
    apply_profile(f"profiles/{profile}.yaml", params)
    train, ext = load_section("train", TrainParams, params), load_variants(params)
    default = load_section("train", TrainParams)
    for v in parallel_train.train_variants():
        assert variant_params(train, v, ext).steps <= train.steps < default.steps, v
