"""Issue 25, one source of parameters: `latentcgan plan` takes the plan and trajectory sections
of the checkout's params.yaml (flags on top) and the planning variant's model; outside a
checkout the defaults, and a missing model is one line naming --model and the shipped weights."""

from __future__ import annotations

import shutil

import pytest
import torch
import yaml
from conftest import REPO

from latentcgan.cli import main
from latentcgan.config import (
    ModelParams,
    PlanParams,
    TrajectoryParams,
    find_checkout,
    planning_params,
    shipped_models,
)
from latentcgan.learning.models import build_model, save_model

CONDITION = "0.65,0,0.55"
START = "0.9413,-1.2464,1.6022,-0.5386,2.5371,-2.1708"
GOAL = "-0.9527,-1.0745,-0.0377,0.1396,-0.1317,0.2585"
QUERY = ["plan", "--condition", CONDITION, "--start", START, "--goal", GOAL]


def _identity_model(path):
    """A tiny model whose E and G are the identity (residual nets with zeroed outputs)."""
    m = build_model(ModelParams(trunk=(8,) * 7, conv_channels=(1,) * 5, obs_width=8, residual=True))
    with torch.no_grad():
        for net in (m.encoder, m.generator):
            net.out.weight.zero_()
            net.out.bias.zero_()
    path.parent.mkdir(parents=True)
    save_model(path, m)


@pytest.fixture
def checkout(tmp_path):
    """A checkout whose params.yaml plans with its own variant, K, waypoints, limits, margin."""
    root = tmp_path / "checkout"
    root.mkdir()
    params = yaml.safe_load((REPO / "params.yaml").read_text())
    params["plan"].update(variant="mine", candidates=3, steps=37)
    params["trajectory"].update(velocity_limit=2.5, clearance=0.015)
    (root / "params.yaml").write_text(yaml.safe_dump(params))
    shutil.copy(REPO / "dvc.yaml", root / "dvc.yaml")
    _identity_model(root / "models/mine/model.pt")
    (root / "sub").mkdir()
    return root


def _plan(args, capsys):
    rc = main(args)
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def test_in_a_checkout_params_yaml_and_its_variant_are_used(checkout, monkeypatch, capsys):
    torch.set_num_threads(1)
    monkeypatch.chdir(checkout / "sub")  # anywhere inside the checkout
    rc, out, err = _plan([*QUERY, "--out", str(checkout / "a.mcap")], capsys)
    assert rc == 0, err
    assert "3 latent curves (37 waypoints" in out, out  # plan.candidates, plan.steps
    assert "of 2.5 rad/s" in out and "margin 1.5 cm" in out, out  # trajectory section
    assert f"plan and trajectory from {checkout / 'params.yaml'}" in out
    # flags override the file
    args = [*QUERY, "--candidates", "1", "--clearance", "0.01", "--out", str(checkout / "b.mcap")]
    rc, out, err = _plan(args, capsys)
    assert rc == 0, err
    assert "latent line (37 waypoints)" in out and "margin 1 cm" in out, out
    assert "of 2.5 rad/s" in out


def test_outside_a_checkout_the_model_flag_and_the_defaults(
    checkout, tmp_path, monkeypatch, capsys
):
    torch.set_num_threads(1)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert find_checkout() is None
    rc, out, err = _plan([*QUERY, "--out", "x.mcap"], capsys)
    assert rc == 2 and err.count("\n") == 1 and err.startswith("error:"), err
    assert "pass --model" in err
    variant = planning_params(REPO)[0].variant
    assert f"the shipped weights are in {REPO / 'models' / variant}" in err, err
    assert shipped_models() == REPO / "models"
    assert not (elsewhere / "x.mcap").exists()
    # with --model it plans, under the code's defaults (a checkpoint records no plan params)
    model = str(checkout / "models/mine")
    rc, out, err = _plan([*QUERY, "--model", model, "--out", "x.mcap"], capsys)
    assert rc == 0, err
    k, steps = PlanParams().candidates, PlanParams().steps
    assert f"{k} latent curves ({steps} waypoints" in out, out
    margin = TrajectoryParams().clearance * 100
    assert f"margin {margin:g} cm" in out and "the defaults (no checkout here)" in out, out
    assert (elsewhere / "x.mcap").stat().st_size > 10_000


def test_a_missing_planning_variant_names_the_flag(checkout, monkeypatch, capsys):
    shutil.rmtree(checkout / "models/mine")
    monkeypatch.chdir(checkout)
    rc, _, err = _plan([*QUERY, "--out", "x.mcap"], capsys)
    assert rc == 2 and err.count("\n") == 1, err
    assert "models/mine/model.pt: no such model (plan.variant of" in err
    assert "pass --model" in err and "dvc repro train@mine" in err
