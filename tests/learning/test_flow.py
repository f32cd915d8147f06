"""The flow extension (model.kind: flow): G a conditional spline flow on the latent cube, E its
exact inverse; trained, saved and loaded like the two-trunk model."""

import dataclasses

import numpy as np
import pytest
import torch

from latentcgan.config import ModelParams, TrainParams, load_variants
from latentcgan.errors import InputError
from latentcgan.learning import train as T
from latentcgan.learning.models import LatentModel, build_networks, load_model, save_model

FLOW = ModelParams(
    conv_channels=(2, 2, 2, 2, 2),
    obs_width=8,
    kind="flow",
    flow_transforms=2,
    flow_bins=4,
    flow_hidden=(8,),
    flow_context=4,
)


def _perturbed(seed=0):
    g, e, d = build_networks(FLOW, seed)
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in g.parameters():
            p.add_(0.3 * torch.randn(p.shape, generator=gen))
    g.eval()
    return g, e, d


def test_flow_starts_as_the_identity_and_e_has_no_weights_of_its_own():
    g, e, _ = build_networks(FLOW, 0)
    g.eval()
    z = torch.rand(7, 6, generator=torch.Generator().manual_seed(1))
    depth = torch.rand(2, 1, 60, 80)
    out = g(z, depth, torch.arange(7) % 2)
    assert torch.allclose(out, z, atol=1e-6)
    assert list(e.parameters()) == [] and e.state_dict() == {}
    assert e.features is g.features


def test_e_is_the_exact_inverse_of_g_and_the_cube_maps_onto_the_cube():
    g, e, _ = _perturbed()
    depth = torch.rand(3, 1, 60, 80, generator=torch.Generator().manual_seed(2))
    idx = torch.arange(300) % 3
    z = torch.rand(300, 6, generator=torch.Generator().manual_seed(3))
    z[:6] = torch.tensor([0.0, 1.0, 0.0, 1.0, 0.0, 1.0])  # corners stay inside
    with torch.no_grad():
        x = g(z, depth, idx)
        back = e(x, depth, idx)
    assert (x - z).abs().max() > 0.02  # the perturbed flow is not the identity
    assert x.min() >= -1e-5 and x.max() <= 1 + 1e-5
    assert (back - z).abs().max() < 1e-4
    # the bijection depends on the condition
    with torch.no_grad():
        other = g(z, depth.flip(0), idx)
    assert (other - x).abs().max() > 1e-3


def test_flow_checkpoint_round_trip_and_numpy_helpers(tmp_path):
    g, e, d = _perturbed(4)
    model = LatentModel(g, e, d, FLOW)
    save_model(tmp_path / "m.pt", model)
    loaded = load_model(tmp_path / "m.pt")
    assert loaded.params.kind == "flow"
    depth = np.random.default_rng(0).random((60, 80)).astype(np.float32)
    z = np.random.default_rng(1).random((5, 6))
    theta = model.generate(z, depth)
    np.testing.assert_array_equal(loaded.generate(z, depth), theta)
    np.testing.assert_allclose(loaded.encode(theta, depth), z, atol=1e-4)


def test_flow_trains_on_the_path_term_without_reconstruction(tiny_data, one_thread):
    ds, depth = tiny_data
    params = TrainParams(
        steps=3, batch_size=16, conditions_per_batch=2, lambda_rec=0.0, validate_every=3
    )
    data = T.prepare_data(ds, depth)
    state = T.init_state(FLOW, params, data.depth)
    batch = T.sample_batch(data, params, torch.Generator().manual_seed(0))
    metrics = T.train_step(state, batch, params)
    assert "loss/rec" not in metrics and np.isfinite(metrics["loss/ge_total"])
    assert state.opt_ge.param_groups[0]["params"]  # G's weights, once
    ids = [id(p) for p in state.opt_ge.param_groups[0]["params"]]
    assert len(ids) == len(set(ids))


def test_variants_may_override_model_keys(tmp_path):
    f = tmp_path / "params.yaml"
    f.write_text(
        "model: {obs_width: 8}\ntrain: {steps: 10}\n"
        "variants:\n  full_flow: {lambda_rec: 0.0, model: {kind: flow, flow_hidden: [8, 8]}}\n"
    )
    ext = load_variants(f)
    mp = T.variant_model_params(ModelParams(obs_width=8), "full_flow", ext)
    assert mp.kind == "flow" and mp.flow_hidden == (8, 8) and mp.obs_width == 8
    assert T.variant_model_params(ModelParams(), "full", ext) == ModelParams()
    tp = T.variant_params(TrainParams(steps=10), "full_flow", ext)
    assert tp == dataclasses.replace(TrainParams(steps=10), lambda_rec=0.0)
    f.write_text("train: {steps: 10}\nvariants:\n  x: {model: {kind: tree}}\n")
    with pytest.raises(InputError, match="model.kind"):
        load_variants(f)
    f.write_text("train: {steps: 10}\nvariants:\n  x: {model: 3}\n")
    with pytest.raises(InputError, match="variants.x.model"):
        load_variants(f)


def test_one_call_on_concatenated_inputs_equals_separate_calls_for_the_flow_only():
    g, e, _ = _perturbed()
    depth = torch.rand(3, 1, 60, 80, generator=torch.Generator().manual_seed(4))
    gen = torch.Generator().manual_seed(5)
    calls = [(torch.rand(n, 6, generator=gen), torch.arange(n) % 3) for n in (5, 9, 2)]
    with torch.no_grad():
        for net in (g, e):
            gates = net.condition_features(depth)
            together = T._evaluate(net, calls, gates)
            assert [len(t) for t in together] == [5, 9, 2]
            for (x, i), t in zip(calls, together, strict=True):
                assert torch.allclose(t, net.forward_features(x, gates, i), atol=1e-6)
    assert T._together(g) and T._together(e)
    # the trunks' batch norm gives each call its own statistics: they are never concatenated
    trunks = build_networks(dataclasses.replace(FLOW, kind="mlp", trunk=(8,) * 7), 0)
    assert not any(T._together(net) for net in trunks)


def _bezier(s, c, g, t):
    u = np.asarray(t)[..., None]
    return (1 - u) ** 2 * s + 2 * u * (1 - u) * c + u**2 * g


def _tiny_path_targets(ds, points: int = 5) -> dict:
    """Two random quadratic Bezier targets per training condition of ``ds``, as the
    ``path_targets`` stage writes them (radians, ``points`` points from t = 0 to 1)."""
    from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER

    ci = np.repeat(np.asarray(ds.condition_index), 2)
    rng = np.random.default_rng(3)
    s, c, g = (rng.uniform(JOINT_LOWER, JOINT_UPPER, (len(ci), 1, 6)) for _ in range(3))
    return {
        "condition_index": ci,
        "start": s[:, 0],
        "goal": g[:, 0],
        "targets": _bezier(s, c, g, np.linspace(0.0, 1.0, points)),
    }


def test_bezier_controls_recovers_the_control_of_sampled_quadratic_curves():
    rng = np.random.default_rng(1)
    s, c, g = (rng.random((5, 1, 6)) for _ in range(3))
    targets = _bezier(s, c, g, np.linspace(0.0, 1.0, 17))  # (5, 17, 6)
    np.testing.assert_allclose(T.bezier_controls(targets), c[:, 0], atol=1e-6)
    with pytest.raises(InputError, match="needs >= 3"):
        T.bezier_controls(targets[:, [0, -1]])


def test_stratified_targets_draw_one_t_per_stratum_and_the_curve_there():
    rng = np.random.default_rng(2)
    s, c, g = (torch.tensor(rng.random((4, 6)), dtype=torch.float32) for _ in range(3))
    gen = torch.Generator().manual_seed(0)
    t, target = T.stratified_targets(s, c, g, 9, gen)
    assert t.shape == (4, 9) and target.shape == (4, 9, 6)
    assert torch.all(t[:, 0] == 0) and torch.all(t[:, -1] == 1)
    stratum = torch.floor(t[:, 1:-1] * 7)  # 7 strata of (0, 1)
    assert torch.equal(stratum, torch.arange(7.0).expand(4, 7))
    want = _bezier(s[:, None].numpy(), c[:, None].numpy(), g[:, None].numpy(), t.numpy())
    np.testing.assert_allclose(target.numpy(), want, atol=1e-6)
    t2, _ = T.stratified_targets(s, c, g, 9, gen)
    assert not torch.equal(t, t2)  # redrawn every step


def test_flow_trains_with_stratified_path_targets(tiny_data, one_thread):
    ds, depth = tiny_data
    paths = _tiny_path_targets(ds)
    params = TrainParams(
        steps=3,
        batch_size=16,
        conditions_per_batch=2,
        lambda_rec=0.0,
        lambda_path=1.0,
        path_sampling="stratified",
        validate_every=3,
    )
    data = T.prepare_data(ds, depth, paths)
    state = T.init_state(FLOW, params, data.depth)
    batch = T.sample_batch(data, params, torch.Generator().manual_seed(0))
    assert batch.path_t is not None and batch.path_t.shape == (len(batch.path_index), 5)
    # the batch's targets are the curves at the drawn t, not at the stored points
    assert not torch.allclose(batch.path_target, data.path_target[: len(batch.path_t)])
    metrics = T.train_step(state, batch, params)
    assert np.isfinite(metrics["loss/path"])
    fixed = T.sample_batch(
        data, dataclasses.replace(params, path_sampling="fixed"), torch.Generator().manual_seed(0)
    )
    assert fixed.path_t is None
    with pytest.raises(InputError, match="path_sampling"):
        dataclasses.replace(params, path_sampling="random").validate()


def test_smooth_triplets_sit_at_both_ends_and_inside_one_waypoint_apart():
    t = T.smooth_triplets(5, 3, 11, torch.Generator().manual_seed(0)).reshape(5, 5, 3)
    h = 0.1
    torch.testing.assert_close(t[:, 0], torch.tensor([0.0, h, 2 * h]).expand(5, 3))
    torch.testing.assert_close(t[:, 1], torch.tensor([1 - 2 * h, 1 - h, 1.0]).expand(5, 3))
    torch.testing.assert_close(t[:, :, 2] - t[:, :, 1], torch.full((5, 5), h))
    assert t.min() >= 0 and t.max() <= 1
    # a batch without path-distillation lines (tiny sizes) has no triplets, and no crash
    assert T.smooth_triplets(0, 3, 11, torch.Generator().manual_seed(0)).shape == (0, 15)


def test_smoothness_loss_is_sum_a2_of_the_line_and_zero_on_straight_lines():
    from latentcgan.learning import losses

    line = torch.linspace(0, 1, 3)[None, None, :, None] * torch.ones(2, 4, 3, 6)
    assert losses.smoothness_loss(line, 200)[0].item() == 0.0
    bent = line.clone()
    bent[:, :, 1] += 0.01  # a = -0.02 per joint
    want = 198 * 6 * 0.02**2
    assert abs(losses.smoothness_loss(bent, 200)[0].item() - want) < 1e-6


def test_flow_trains_with_the_smoothness_term(tiny_data, one_thread):
    ds, depth = tiny_data
    paths = _tiny_path_targets(ds)
    params = TrainParams(
        steps=3,
        batch_size=16,
        conditions_per_batch=2,
        lambda_rec=0.0,
        lambda_path=1.0,
        lambda_smooth=10.0,
        validate_every=3,
    )
    data = T.prepare_data(ds, depth, paths)
    state = T.init_state(FLOW, params, data.depth)
    batch = T.sample_batch(data, params, torch.Generator().manual_seed(0))
    assert batch.smooth_t.shape == (len(batch.path_index), 12)
    metrics = T.train_step(state, batch, params)
    assert np.isfinite(metrics["loss/smooth"])
    with pytest.raises(InputError, match="lambda_smooth"):
        dataclasses.replace(params, lambda_smooth=-1.0).validate()


def test_path_loss_weighs_curves_and_alike_weights_change_nothing():
    """``path_graze_weight`` (issue 24): ``curve_weight`` is a weighted mean over the curves."""
    from latentcgan.learning import losses

    gen = torch.Generator().manual_seed(4)
    line, target = torch.rand(3, 5, 6, generator=gen), torch.rand(3, 5, 6, generator=gen)
    w = torch.tensor([10.0, 1.0, 1.0, 1.0, 10.0])
    plain, _ = losses.path_loss(line, target, w)
    alike, _ = losses.path_loss(line, target, w, torch.full((3,), 0.4))
    torch.testing.assert_close(alike, plain)
    per = (((line - target) ** 2).sum(2) * w).sum(1) / w.sum()  # (3,) each curve's loss
    only_first, _ = losses.path_loss(line, target, w, torch.tensor([1.0, 0.0, 0.0]))
    torch.testing.assert_close(only_first, per[0])
    mixed, _ = losses.path_loss(line, target, w, torch.tensor([1.0, 0.25, 0.5]))
    torch.testing.assert_close(mixed, (per[0] + 0.25 * per[1] + 0.5 * per[2]) / 1.75)


def test_graze_weights_come_from_each_targets_clearance_at_its_own_condition(tiny_data, one_thread):
    from latentcgan.world.conditions import conditions
    from latentcgan.world.scene import Scene

    ds, depth = tiny_data
    paths = _tiny_path_targets(ds)
    data = T.prepare_data(ds, depth, paths, target_clearance=True)
    assert data.path_clearance is not None and data.path_clearance.shape == (len(paths["start"]),)
    grid = {g.index: g for g in conditions("train")}
    i = 1
    scene = Scene(grid[int(paths["condition_index"][i])].condition)
    want = scene.check(paths["targets"][i]).clearance.min()
    assert data.path_clearance[i].item() == pytest.approx(want, abs=1e-6)
    params = TrainParams(
        steps=2,
        batch_size=16,
        conditions_per_batch=2,
        lambda_rec=0.0,
        lambda_path=1.0,
        path_graze_weight=-0.75,
        path_graze_m=0.05,
    )
    # the same draw without the weights picks the same curves: their clearances give the weights
    plain = T.sample_batch(
        data, dataclasses.replace(params, path_graze_weight=0.0), torch.Generator().manual_seed(0)
    )
    assert plain.path_weight is None
    picked = [
        int(np.flatnonzero((data.path_target == t).all(dim=(1, 2)).numpy())[0])
        for t in plain.path_target
    ]
    for m in (0.05, 2.0):  # 2 m: every target is "near", most in between
        p = dataclasses.replace(params, path_graze_m=m)
        batch = T.sample_batch(data, p, torch.Generator().manual_seed(0))
        assert batch.path_weight is not None and len(batch.path_weight) == len(picked)
        near = np.clip(1.0 - data.path_clearance[picked].numpy() / m, 0.0, 1.0)
        np.testing.assert_allclose(batch.path_weight.numpy(), 1.0 - 0.75 * near, rtol=1e-6)
    assert ((batch.path_weight > 0.26) & (batch.path_weight < 0.99)).any()
    state = T.init_state(FLOW, params, data.depth)
    assert np.isfinite(T.train_step(state, batch, params)["loss/path"])


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("path_graze_m", 0.0, "path_graze_m: expected > 0"),
        ("path_graze_m", float("nan"), "path_graze_m: expected > 0"),
        ("path_graze_weight", -1.5, "path_graze_weight: expected >= -1"),
        ("path_graze_weight", float("nan"), "path_graze_weight: expected >= -1"),
    ],
)
def test_graze_params_are_validated(key, value, match):
    with pytest.raises(InputError, match=match):
        dataclasses.replace(TrainParams(), **{key: value}).validate()


def test_flow_trains_with_the_real_checker_push_on_its_own_colliding_line_codes(
    tiny_data, one_thread
):
    # issue 24: the hard negatives' push term on the flow (E = G^-1, so the lines' ends stay
    # exact whatever the term does to their interiors)
    from latentcgan.world.scene import Scene

    ds, depth = tiny_data
    params = TrainParams(
        steps=4,
        batch_size=16,
        conditions_per_batch=2,
        lambda_rec=0.0,
        lambda_path=1.0,
        hardneg_every=1,
        hardneg_pairs=4,
        hardneg_points=8,
        lambda_hardneg_d=0.0,
        lambda_hardneg_g=0.0,
        lambda_hardneg_push=10.0,
    )
    data = T.prepare_data(ds, depth, _tiny_path_targets(ds))
    state = T.init_state(FLOW, params, data.depth)
    # perturb G so that its lines cross the shelf somewhere
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for p in state.generator.parameters():
            p.add_(0.3 * torch.randn(p.shape, generator=gen))
    scene, rng = Scene(), torch.Generator().manual_seed(0)
    metrics = [
        T.train_step(state, T.sample_batch(data, params, rng), params, data, scene)
        for _ in range(3)
    ]
    assert state.hard.found > 0
    filled = state.hard.count > 0
    n = int(state.hard.count[filled][0])
    assert (state.hard.deficit[filled][0, :n] > 0).all()
    assert (state.hard.grad[filled][0, :n].abs().sum(dim=1) > 0).all()
    # the term is in the loss once the buffer holds entries (mined at the end of step 1)
    assert "loss/hardneg_push" in metrics[-1] and np.isfinite(metrics[-1]["loss/hardneg_push"])
