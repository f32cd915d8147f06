"""Training at tiny sizes: one optimiser step, resume = uninterrupted, the DVC train stage."""

import dataclasses
import json

import numpy as np
import pytest
import torch
from conftest import BIN, run_in, tiny_train_params

from latentcgan.config import TrainParams
from latentcgan.errors import InputError
from latentcgan.learning import losses
from latentcgan.learning import train as T
from latentcgan.learning.models import load_model

MODEL, PARAMS = tiny_train_params()


def test_variant_params():
    p = TrainParams(steps=100, ablation_steps=40, lambda_line=5.0)
    assert T.variant_params(p, "full") == p
    no_map = T.variant_params(p, "no_map")
    assert no_map.lambda_map == 0 and no_map.steps == 40 and no_map.lambda_line == 5.0
    no_col = T.variant_params(p, "no_col")
    assert (no_col.lambda_col, no_col.lambda_col_shelf, no_col.lambda_line) == (0, 0, 0)
    with pytest.raises(InputError, match="variant"):
        T.variant_params(p, "nope")


def test_batches_follow_the_labels(tiny_data):
    ds, depth = tiny_data
    data = T.prepare_data(ds, depth)
    batch = T.sample_batch(data, PARAMS, torch.Generator().manual_seed(0))
    cond = batch.cond[batch.index].numpy()
    free = ~ds.collision
    x = ds.joints_scaled
    i_free = [
        np.flatnonzero(np.all(np.isclose(x, r, atol=1e-7), axis=1))[0] for r in batch.x_free.numpy()
    ]
    i_col = [
        np.flatnonzero(np.all(np.isclose(x, r, atol=1e-7), axis=1))[0] for r in batch.x_col.numpy()
    ]
    assert free[i_free, cond].all() and not free[i_col, cond].any()
    assert batch.depth.shape == (4, 1, 60, 80) and len(batch.line_t) == 8


def test_one_optimiser_step_lowers_the_loss_on_a_fixed_batch(tiny_data):
    ds, depth = tiny_data
    data = T.prepare_data(ds, depth)
    state = T.init_state(MODEL, PARAMS)
    batch = T.sample_batch(data, PARAMS, torch.Generator().manual_seed(1))
    g, e = state.generator, state.encoder
    opt = torch.optim.Adam([*g.parameters(), *e.parameters()], lr=1e-3)

    def loss():
        z_free = e(batch.x_free, batch.depth, batch.index)
        rec, _ = losses.reconstruction_loss(
            batch.x_free,
            g(z_free, batch.depth, batch.index),
            batch.z,
            e(g(batch.z, batch.depth, batch.index), batch.depth, batch.index),
        )
        mapping, _ = losses.map_loss(batch.x_free, g(batch.x_free, batch.depth, batch.index))
        return 100 * rec + 10 * mapping

    g.train(), e.train()
    before = loss()
    opt.zero_grad()
    before.backward()
    opt.step()
    assert float(loss().detach()) < float(before.detach())


def _run(tiny_data, tmp_path, name, **kw):
    ds, depth = tiny_data
    d = tmp_path / name
    return T.train(
        MODEL, PARAMS, "full", ds, depth, d / "model.pt", d / "live", d / "resume.pt", **kw
    ), d


def test_interrupted_and_resumed_run_ends_where_an_uninterrupted_one_ends(tiny_data, tmp_path):
    whole, a = _run(tiny_data, tmp_path, "whole")
    part, b = _run(tiny_data, tmp_path, "parts", stop_after=3)
    assert part == {"interrupted_at": 3} and (b / "resume.pt").is_file()
    assert not (b / "model.pt").exists()
    rest, _ = _run(tiny_data, tmp_path, "parts")
    assert rest["resumed_from"] == 3 and not (b / "resume.pt").exists()
    ma, mb = load_model(a / "model.pt"), load_model(b / "model.pt")
    assert ma.step == mb.step == 8
    for net in ("generator", "encoder", "discriminator"):
        sa, sb = getattr(ma, net).state_dict(), getattr(mb, net).state_dict()
        assert all(torch.equal(sa[k], sb[k]) for k in sa), net
    # DVCLive curves continue: one row per logged step, no duplicates after the resume
    head, *rows = (b / "live" / "plots" / "metrics" / "loss" / "rec.tsv").read_text().splitlines()
    col = head.split("\t").index("step")
    steps = [int(r.split("\t")[col]) for r in rows]
    assert steps == sorted(set(steps)) and steps[-1] == 8
    assert whole["validation"]["conditions"] == 1 and "quality_test" in whole


def test_checkpoint_from_other_params_is_not_resumed(tiny_data, tmp_path):
    ds, depth = tiny_data
    d = tmp_path / "x"
    T.train(MODEL, PARAMS, "full", ds, depth, d / "model.pt", None, d / "resume.pt", stop_after=2)
    other = dataclasses.replace(PARAMS, seed=5)
    out = T.train(MODEL, other, "full", ds, depth, d / "model.pt", None, d / "resume.pt")
    assert out["resumed_from"] == 0


def test_train_stage_runs_the_three_variants(repo_copy):
    run_in(repo_copy, [str(BIN / "dvc"), "repro", "train"])
    for variant, steps in (("full", 12), ("no_map", 6), ("no_col", 6)):
        model = load_model(repo_copy / "models" / variant / "model.pt")
        assert model.step == steps and model.variant == variant
        metrics = json.loads((repo_copy / "metrics" / "train" / f"{variant}.json").read_text())
        assert metrics["steps"] == steps and "a/generated_any" in metrics["quality_test"]
        assert (repo_copy / "logs" / "train" / variant / "plots" / "metrics" / "loss").is_dir()
        assert not (repo_copy / "checkpoints" / variant / "resume.pt").exists()


def test_device_param_is_validated():
    with pytest.raises(InputError, match="train.device"):
        TrainParams(device="tpu").validate()
