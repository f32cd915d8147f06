"""Data-parallel training (learning/distributed.py): the batch split, and 2 gloo processes under
torchrun against 1 process with the same global batch."""

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import run_in, tiny_train_params

from latentcgan.config import CollectParams, to_dict
from latentcgan.errors import InputError
from latentcgan.learning import distributed
from latentcgan.learning import train as T
from latentcgan.learning.models import load_model
from latentcgan.world.dataset import collect, load_dataset

WORKER = Path(__file__).with_name("ddp_worker.py")
MODEL, PARAMS = tiny_train_params()  # BN + SN on, the classifier and its optimiser too
PARAMS = dataclasses.replace(PARAMS, validate_every=4)
TWO = distributed.Context(rank=1, world_size=2)


@pytest.fixture(scope="module")
def tiny_files(tmp_path_factory):
    out = tmp_path_factory.mktemp("ddp")
    collect(
        CollectParams(n_postures=200, seed=3, workers=1, shard_size=200, chunk_size=200),
        out / "dataset",
    )
    np.save(out / "depth.npy", np.random.default_rng(0).random((495, 60, 80)).astype(np.float32))
    return out


def test_every_batch_field_is_sharded_or_shared():
    fields = {f.name for f in dataclasses.fields(T.Batch)}
    listed = [
        *distributed.PER_SAMPLE,
        *distributed.PER_LINE,
        *distributed.SHARED,
        *distributed.EXTENSION,
    ]
    assert fields == set(listed) and len(listed) == len(fields)


def test_the_extensions_are_refused_under_torchrun():
    for key, value in (("hardneg_every", 10), ("lambda_path", 1.0)):
        with pytest.raises(InputError, match=f"train.{key}"):
            distributed.check_params(dataclasses.replace(PARAMS, **{key: value}), TWO)
    distributed.check_params(dataclasses.replace(PARAMS, hardneg_every=10), distributed.SINGLE)


def test_a_rank_keeps_every_nth_sample_line_point_first_and_all_images(tiny_files):
    data = T.prepare_data(load_dataset(tiny_files / "dataset"), np.load(tiny_files / "depth.npy"))
    batch = T.sample_batch(data, PARAMS, torch.Generator().manual_seed(0))
    assert distributed.shard_batch(batch, distributed.SINGLE) is batch
    shards = [distributed.shard_batch(batch, dataclasses.replace(TWO, rank=r)) for r in (0, 1)]
    for name in distributed.PER_SAMPLE + distributed.PER_LINE:
        whole = getattr(batch, name)
        parts = [getattr(s, name) for s in shards]
        assert [len(p) for p in parts] == [len(whole) // 2] * 2, name
        assert torch.equal(torch.stack(parts, 1).reshape(whole.shape), whole), name
    for s in shards:  # the latent-line rows stay the first rows of each shard, with their index
        assert len(s.line_t) == 4 and torch.equal(
            s.index[:4], batch.index[s.index.new_tensor([0, 2, 4, 6]) + (s is shards[1])]
        )
        assert torch.equal(s.depth, batch.depth) and torch.equal(s.cond, batch.cond)


def test_a_batch_that_does_not_split_is_refused():
    with pytest.raises(InputError, match="train.batch_size: 31"):
        distributed.check_params(dataclasses.replace(PARAMS, batch_size=31), TWO)
    with pytest.raises(InputError, match="latent-line points"):
        distributed.check_params(dataclasses.replace(PARAMS, line_fraction=3 / 32), TWO)
    distributed.check_params(dataclasses.replace(PARAMS, batch_size=30), distributed.SINGLE)


def test_one_process_trains_exactly_the_plain_loop(tiny_files, tmp_path):
    """Without torchrun every hook is the identity: train() gives bit for bit the weights of
    the bare init_state / sample_batch / train_step loop (the code path before DDP existed)."""
    ds, depth = load_dataset(tiny_files / "dataset"), np.load(tiny_files / "depth.npy")
    d = tmp_path / "one"
    T.train(MODEL, PARAMS, "full", ds, depth, d / "model.pt", None, d / "resume.pt")
    data = T.prepare_data(ds, depth)
    state = T.init_state(MODEL, PARAMS, data.depth)
    for mod in state.modules().values():
        mod.train()
    while state.step < PARAMS.steps:
        T.train_step(state, T.sample_batch(data, PARAMS, state.rng), PARAMS)
    model = load_model(d / "model.pt")
    for net in ("generator", "encoder", "discriminator"):
        saved, plain = getattr(model, net).state_dict(), getattr(state, net).state_dict()
        assert saved.keys() == plain.keys()
        assert all(torch.equal(saved[k], plain[k]) for k in saved), net


def _torchrun(tiny_files, out: Path, **job) -> list[dict]:
    out.mkdir(parents=True, exist_ok=True)
    spec = {
        "out": str(out),
        "model": to_dict(MODEL),
        "train": to_dict(PARAMS),
        "variant": "full",
        "dataset": str(tiny_files / "dataset"),
        "depth": str(tiny_files / "depth.npy"),
        **job,
    }
    (out / "job.json").write_text(json.dumps(spec))
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2"]
    run_in(out, [*cmd, str(WORKER), str(out / "job.json")], timeout=300)
    return [torch.load(out / f"rank{r}.pt", weights_only=False) for r in (0, 1)]


def _curve(live: Path, name: str) -> dict[int, float]:
    head, *rows = (live / "plots" / "metrics" / f"{name}.tsv").read_text().splitlines()
    assert head.split("\t") == ["step", name.split("/")[-1]]
    steps = [int(r.split("\t")[0]) for r in rows]
    assert steps == sorted(set(steps)), f"{name}: rows logged twice"
    return {int(r.split("\t")[0]): float(r.split("\t")[1]) for r in rows}


def test_two_gloo_processes_train_like_one_and_resume(tiny_files, tmp_path):
    ds, depth = load_dataset(tiny_files / "dataset"), np.load(tiny_files / "depth.npy")
    one = tmp_path / "one"
    T.train(MODEL, PARAMS, "full", ds, depth, one / "model.pt", one / "live", one / "resume.pt")
    ranks = _torchrun(tiny_files, tmp_path / "two")
    two = tmp_path / "two"

    # the same loss curves, to float rounding
    for name in ("loss/d_total", "loss/gan_g", "loss/rec", "loss/map", "loss/classifier"):
        a, b = _curve(one / "live", name), _curve(two / "live", name)
        assert a.keys() == b.keys() and max(a) == 8, name
        np.testing.assert_allclose([b[s] for s in a], list(a.values()), rtol=1e-4, err_msg=name)
    # a loadable model (written by rank 0 only), close to the one-process model
    m1, m2 = load_model(one / "model.pt"), load_model(two / "model.pt")
    assert m2.step == 8 and ranks[0]["world_size"] == 2 and "validation" in ranks[0]["result"]
    assert ranks[1]["result"] == {"variant": "full", "steps": 8, "rank": 1}
    assert not (two / "resume.pt").exists()
    # (compared by outputs: the biases in front of a BN layer get a zero gradient up to rounding,
    # which Adam turns into +-lr steps of either sign, and BN cancels them)
    gen = torch.Generator().manual_seed(0)
    x, img = torch.rand(256, 6, generator=gen), torch.rand(4, 1, 60, 80, generator=gen)
    with torch.no_grad():
        for net in ("generator", "encoder", "discriminator"):
            out1, out2 = (getattr(m, net)(x, img, torch.arange(256) % 4) for m in (m1, m2))
            torch.testing.assert_close(out2, out1, rtol=0, atol=1e-3, msg=net)
    # the replicas are one model: parameters, BN running statistics, SN power-iteration vectors
    s0, s1 = ranks[0]["state"], ranks[1]["state"]
    assert any("running_var" in k for k in s0) and any("_u" in k for k in s0)
    assert s0.keys() == s1.keys() and all(torch.equal(s0[k], s1[k]) for k in s0)

    # interrupted after 3 steps (killed right after a checkpoint), then resumed: same end
    parts = tmp_path / "parts"
    first = _torchrun(tiny_files, parts, stop_after=3)
    assert [r["result"] for r in first] == [{"interrupted_at": 3}] * 2
    assert (parts / "resume.pt").is_file() and not (parts / "model.pt").exists()
    rest = _torchrun(tiny_files, parts)
    assert rest[0]["result"]["resumed_from"] == 3 and not (parts / "resume.pt").exists()
    assert all(torch.equal(rest[r]["state"][k], ranks[r]["state"][k]) for r in (0, 1) for k in s0)
    mp = load_model(parts / "model.pt")
    for net in ("generator", "encoder", "discriminator"):
        sa, sb = getattr(m2, net).state_dict(), getattr(mp, net).state_dict()
        assert all(torch.equal(sa[k], sb[k]) for k in sa), net
    # one row per logged step (the window the interruption cut averages fewer steps, as in one
    # process), the same values after it
    resumed, whole = _curve(parts / "live", "loss/rec"), _curve(two / "live", "loss/rec")
    assert resumed.keys() == whole.keys() and resumed[8] == whole[8]
