"""Weight averaging (issue 24, ``train.ema_decay`` > 0): model.pt holds the exponential moving
average of G's and E's weights, the training itself is unchanged, resume keeps the average, and
with the key at 0 a run records (and so writes) what it wrote before the key existed."""

import dataclasses

import pytest
import torch
from conftest import tiny_train_params

from latentcgan.config import TrainParams
from latentcgan.errors import InputError
from latentcgan.learning import train as T
from latentcgan.learning.models import load_model

MODEL, PARAMS = tiny_train_params()
STEPS = 4
DECAY = 0.5  # large weights on early steps: an average the last step's weights cannot pass for
EMA = dataclasses.replace(PARAMS, steps=STEPS, ema_decay=DECAY, quality_conditions=0)


def _train(tiny_data, tmp_path, name, params, **kw):
    ds, depth = tiny_data
    d = tmp_path / name
    out = T.train(
        MODEL, params, "full", ds, depth, d / "model.pt", d / "live", d / "resume.pt", **kw
    )
    return out, None if "interrupted_at" in out else load_model(d / "model.pt")


def _params(net) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in net.named_parameters()}


def test_the_saved_g_and_e_are_the_average_of_the_steps_weights(tiny_data, tmp_path):
    _, averaged = _train(tiny_data, tmp_path, "ema", EMA)
    live = []  # the weights after each step, from runs ending there (constant lr: the same run)
    for k in range(1, STEPS + 1):
        off = dataclasses.replace(EMA, steps=k, ema_decay=0.0)
        live.append(_train(tiny_data, tmp_path, f"off{k}", off)[1])
    last = live[-1]
    for net in ("generator", "encoder"):
        expected = _params(getattr(live[0], net))  # the first update copies the weights
        for model in live[1:]:
            for name, w in _params(getattr(model, net)).items():
                expected[name] = DECAY * expected[name] + (1 - DECAY) * w
        got = _params(getattr(averaged, net))
        assert got.keys() == expected.keys()
        for name in got:
            torch.testing.assert_close(got[name], expected[name], rtol=1e-5, atol=1e-6)
        assert any(not torch.equal(got[n], _params(getattr(last, net))[n]) for n in got)
        # buffers (batch-norm statistics, spectral-norm vectors) stay the last step's
        for (name, b), (_, b_last) in zip(
            getattr(averaged, net).named_buffers(), getattr(last, net).named_buffers(), strict=True
        ):
            assert torch.equal(b, b_last), name
    # D is not averaged and trained as without the key
    for a, b in zip(
        averaged.discriminator.state_dict().values(),
        last.discriminator.state_dict().values(),
        strict=True,
    ):
        assert torch.equal(a, b)
    assert averaged.train_params["ema_decay"] == DECAY


def test_a_resumed_run_keeps_the_average(tiny_data, tmp_path):
    _, whole = _train(tiny_data, tmp_path, "whole", EMA)
    part, _ = _train(tiny_data, tmp_path, "parts", EMA, stop_after=2)
    assert part == {"interrupted_at": 2}
    rest, resumed = _train(tiny_data, tmp_path, "parts", EMA)
    assert rest["resumed_from"] == 2
    for net in ("generator", "encoder"):
        a, b = _params(getattr(whole, net)), _params(getattr(resumed, net))
        assert all(torch.equal(a[n], b[n]) for n in a)


def test_a_flows_e_is_the_inverse_of_the_averaged_g(tiny_data, tmp_path):
    flow = dataclasses.replace(
        MODEL, kind="flow", flow_transforms=2, flow_bins=4, flow_hidden=(8, 8), flow_context=4
    )
    params = dataclasses.replace(EMA, lambda_rec=0.0)
    ds, depth = tiny_data
    runs = {}
    for name, decay in (("ema", DECAY), ("off", 0.0)):
        d = tmp_path / name
        p = dataclasses.replace(params, ema_decay=decay)
        T.train(flow, p, "full", ds, depth, d / "model.pt", None, d / "resume.pt")
        runs[name] = load_model(d / "model.pt")
    g_ema, g_off = _params(runs["ema"].generator), _params(runs["off"].generator)
    assert any(not torch.equal(g_ema[n], g_off[n]) for n in g_ema)
    assert not list(runs["ema"].encoder.parameters())  # E = G^-1 holds no weights of its own
    x = torch.rand(16, 6, generator=torch.Generator().manual_seed(0))
    gates = runs["ema"].generator.condition_features(torch.as_tensor(depth[:1]))
    index = torch.zeros(16, dtype=torch.long)
    with torch.no_grad():
        z = runs["ema"].encoder.forward_features(x, gates, index)
        back = runs["ema"].generator.forward_features(z, gates, index)
    torch.testing.assert_close(back, x, rtol=0, atol=1e-4)


def test_ema_off_records_no_key():
    assert TrainParams().ema_decay == 0.0
    assert "ema_decay" not in T.recorded_params(PARAMS)
    assert T.recorded_params(EMA)["ema_decay"] == DECAY


@pytest.mark.parametrize("value", [-0.1, 1.0, 1.5])
def test_bad_decays_are_refused(value):
    with pytest.raises(InputError, match="train.ema_decay"):
        dataclasses.replace(EMA, ema_decay=value).validate()


def test_averaging_and_selection_together_are_refused():
    with pytest.raises(InputError, match="train.ema_decay and train.select_every"):
        dataclasses.replace(EMA, select_every=2).validate()
