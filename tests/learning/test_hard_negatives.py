"""Issue 11 extensions of the training loop: real-checker hard negatives, the line-penalty
curriculum, and a golden value showing that with them off training is what it was."""

import dataclasses

import numpy as np
import pytest
import torch
from conftest import tiny_train_params

from latentcgan.config import TrainParams
from latentcgan.errors import InputError
from latentcgan.learning import hard_negatives as H
from latentcgan.learning import losses as L
from latentcgan.learning import train as T
from latentcgan.learning.models import load_model
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER, Scene, scale_joints, unscale_joints

MODEL, PARAMS = tiny_train_params()
PARAMS = dataclasses.replace(PARAMS, quality_conditions=0)
HARD = dataclasses.replace(PARAMS, hardneg_every=2, hardneg_pairs=4, hardneg_points=8)
#: sums and absolute sums of G, E, D's float state after 8 steps of PARAMS, recorded with the
#: code before the extensions existed (commit 6b75fc8, on an Intel Xeon): off, they change
#: nothing. Float kernels differ between CPUs (an AMD EPYC gives up to 6e-6 relative after the 8
#: steps), hence the tolerance RTOL: far below what any change of the losses or the sampling does.
RTOL = 5e-5
GOLDEN = [
    4930.603654809147,
    5453.738770201449,
    4961.094576977717,
    5466.854371508642,
    4959.938919795895,
    5442.277136574281,
]


def _weights(path) -> list[float]:
    m = load_model(path)
    vals = []
    for net in (m.generator, m.encoder, m.discriminator):
        tensors = [t.double() for t in net.state_dict().values() if t.is_floating_point()]
        vals += [sum(float(t.sum()) for t in tensors), sum(float(t.abs().sum()) for t in tensors)]
    return vals


def test_with_the_extensions_off_training_is_unchanged(tiny_data, tmp_path):
    ds, depth = tiny_data
    T.train(MODEL, PARAMS, "full", ds, depth, tmp_path / "m.pt", None, tmp_path / "ck.pt")
    assert _weights(tmp_path / "m.pt") == pytest.approx(GOLDEN, rel=RTOL)


def test_mining_keeps_exactly_the_colliding_line_postures(tiny_data):
    ds, depth = tiny_data
    data = T.prepare_data(ds, depth)
    state = T.init_state(MODEL, HARD, data.depth)
    batch = T.sample_batch(data, HARD, state.rng)
    g, e = state.generator, state.encoder
    g.eval()  # as the test checks G below in eval mode
    with torch.no_grad():
        gates_g, gates_e = g.condition_features(batch.depth), e.condition_features(batch.depth)
    scene = Scene()
    m = H.mine(
        state.hard, g, e, gates_g, gates_e, batch.cond, data.endpoints, data.x,
        data.condition_of, scene, pairs=4, points=8,
    )  # fmt: skip
    assert state.hard.mined == 4 * 4 * 8
    assert m["hardneg/line_colliding_fraction"] == state.hard.found / state.hard.mined
    stored = 0
    for column in batch.cond.tolist():
        n = int(state.hard.count[column])
        stored += n
        if n:
            scene.set_condition(data.condition_of[column])
            theta = unscale_joints(state.hard.x[column, :n].double().numpy())
            res = scene.check(theta)
            assert res.collision.all()
            assert (res.shelf_collision == state.hard.shelf[column, :n].numpy()).all()
            # the stored posture is G of the stored code under that condition's image
            k = batch.cond.tolist().index(column)
            idx = torch.full((n,), k, dtype=torch.long)
            with torch.no_grad():
                g.eval()
                x = g.forward_features(state.hard.z[column, :n], gates_g, idx).clamp(0, 1)
            assert torch.allclose(x, state.hard.x[column, :n], atol=1e-6)
    assert stored == state.hard.found > 0  # an untrained G collides somewhere on 128 codes
    assert g.training is False and e.training is True  # mine() restored the modes it found


def test_ring_buffer_overwrites_the_oldest_and_draws_only_filled_slots():
    buf = H.HardNegatives.empty(3, capacity=4, seed=0)
    for i in range(6):
        buf.add(1, torch.full((1, 6), float(i)), torch.zeros(1, 6), torch.tensor([True]))
    assert int(buf.count[1]) == 4 and sorted(buf.z[1, :, 0].tolist()) == [2.0, 3.0, 4.0, 5.0]
    z, _, _, valid, deficit, grad = buf.draw(torch.tensor([0, 1, 1, 2]))
    assert valid.tolist() == [0.0, 1.0, 1.0, 0.0] and z[1, 0] >= 2.0
    # without the push term's values the slots hold zeros (the term is then 0 for them)
    assert deficit.tolist() == [0.0] * 4 and grad.abs().sum() == 0


def test_contact_push_is_the_gradient_of_the_contact_deficit():
    scene = Scene()
    rng = np.random.default_rng(3)
    theta = rng.uniform(JOINT_LOWER, JOINT_UPPER, size=(400, 6))
    theta = theta[scene.collides(theta)][:6]
    assert len(theta) == 6
    push = 0.01
    deficit, grad = H.contact_push(scene, theta, push)
    assert (deficit > 0).all()  # every colliding posture has a contact below 1 cm
    h = 1e-6
    for i in range(len(theta)):
        x0 = scale_joints(theta[i])
        fd = np.zeros(6)
        for j in range(6):
            step = np.zeros(6)
            step[j] = h
            up, _ = H.contact_push(scene, unscale_joints(x0 + step)[None], push)
            down, _ = H.contact_push(scene, unscale_joints(x0 - step)[None], push)
            fd[j] = (up[0] - down[0]) / (2 * h)
        assert np.allclose(grad[i], fd, rtol=1e-3, atol=1e-3 * max(1.0, np.abs(fd).max()))
    # a free posture far from everything has no deficit at all
    free = theta[:1] * 0.0
    free[0, 1] = -np.pi / 2  # the arm upright
    scene_free = scene.check(free)
    assert not scene_free.collision
    d0, g0 = H.contact_push(scene, free, push)
    assert d0[0] == 0.0 and not g0.any()


def test_push_loss_is_the_hinge_of_the_linearised_deficit():
    x0 = torch.zeros(3, 6)
    grad = torch.zeros(3, 6)
    grad[:, 0] = -2.0  # deficit falls 2 m per unit of joint 1
    deficit = torch.tensor([0.1, 0.1, 0.1])
    valid = torch.tensor([1.0, 1.0, 0.0])
    x = torch.zeros(3, 6, requires_grad=True)
    with torch.no_grad():
        x[1, 0] = 0.1  # moved 0.2 m worth: freed by the linearisation
    loss, m = L.hard_negative_push_loss(x, x0, deficit, grad, valid)
    assert float(loss.detach()) == pytest.approx(0.05) and m["hardneg/push_active"] == 0.5
    loss.backward()
    # only the still-colliding valid slot gets a gradient, along -grad / n_valid
    assert x.grad[0].tolist() == pytest.approx([-1.0, 0, 0, 0, 0, 0])
    assert not x.grad[1].any() and not x.grad[2].any()


def test_mining_with_the_push_term_stores_each_posture_deficit_and_gradient(tiny_data):
    ds, depth = tiny_data
    params = dataclasses.replace(HARD, lambda_hardneg_push=10.0)
    data = T.prepare_data(ds, depth)
    state = T.init_state(MODEL, params, data.depth)
    batch = T.sample_batch(data, params, state.rng)
    g, e = state.generator, state.encoder
    with torch.no_grad():
        gates_g, gates_e = g.condition_features(batch.depth), e.condition_features(batch.depth)
    scene = Scene()
    H.mine(
        state.hard, g, e, gates_g, gates_e, batch.cond, data.endpoints, data.x,
        data.condition_of, scene, pairs=4, points=8, push_m=params.hardneg_push_m,
    )  # fmt: skip
    assert state.hard.found > 0
    for column in batch.cond.tolist():
        n = int(state.hard.count[column])
        if n:
            scene.set_condition(data.condition_of[column])
            theta = unscale_joints(state.hard.x[column, :n].double().numpy())
            deficit, grad = H.contact_push(scene, theta, params.hardneg_push_m)
            assert (state.hard.deficit[column, :n].numpy() > 0).all()
            assert np.allclose(state.hard.deficit[column, :n].numpy(), deficit, rtol=1e-5)
            assert np.allclose(state.hard.grad[column, :n].numpy(), grad, rtol=1e-4, atol=1e-4)


def test_training_with_the_push_term_runs_and_changes_training(tiny_data, tmp_path):
    ds, depth = tiny_data
    push = dataclasses.replace(HARD, lambda_hardneg_push=10.0)
    T.train(MODEL, push, "full", ds, depth, tmp_path / "p.pt", None, tmp_path / "ck_p.pt")
    T.train(MODEL, HARD, "full", ds, depth, tmp_path / "h.pt", None, tmp_path / "ck_h.pt")
    assert _weights(tmp_path / "p.pt") != _weights(tmp_path / "h.pt")


def test_training_with_hard_negatives_runs_and_resumes_exactly(tiny_data, tmp_path):
    ds, depth = tiny_data
    a, b = tmp_path / "a", tmp_path / "b"
    T.train(MODEL, HARD, "full", ds, depth, a / "m.pt", None, a / "ck.pt")
    out = T.train(MODEL, HARD, "full", ds, depth, b / "m.pt", None, b / "ck.pt", stop_after=4)
    assert out == {"interrupted_at": 4}
    saved = torch.load(b / "ck.pt", weights_only=False)["state"]
    assert saved["hard_negatives"]["mined"] > 0  # the buffer is in the checkpoint
    T.train(MODEL, HARD, "full", ds, depth, b / "m.pt", None, b / "ck.pt")
    assert _weights(a / "m.pt") == _weights(b / "m.pt")
    # it did change training: against the same 8 steps without it, on this machine (deterministic,
    # so any difference is the extension's; after 8 steps it is ~1e-5 relative, within RTOL)
    T.train(MODEL, PARAMS, "full", ds, depth, tmp_path / "off.pt", None, tmp_path / "ck_off.pt")
    assert _weights(a / "m.pt") != _weights(tmp_path / "off.pt")


def test_line_curriculum_ramp():
    p = TrainParams(line_start_step=10, line_ramp_steps=4)
    assert [T.line_ramp(p, s) for s in (0, 9, 10, 11, 13, 100)] == [0, 0, 0.25, 0.5, 1, 1]
    assert T.line_ramp(TrainParams(), 0) == 1.0


def test_extension_params_are_validated():
    with pytest.raises(InputError, match="train.hardneg_fraction"):
        TrainParams(hardneg_fraction=1.5).validate()
    with pytest.raises(InputError, match="train.hardneg_every"):
        TrainParams(hardneg_every=-1).validate()
    with pytest.raises(InputError, match="train.hardneg_points"):
        TrainParams(hardneg_points=0).validate()
    with pytest.raises(InputError, match="train.lambda_hardneg_push"):
        TrainParams(lambda_hardneg_push=-1.0).validate()
    with pytest.raises(InputError, match="train.hardneg_push_m"):
        TrainParams(hardneg_push_m=0.2).validate()


def _tiny_targets():
    from latentcgan.config import PathTargetsParams
    from latentcgan.planning.bezier import distillation_targets

    params = PathTargetsParams(max_conditions=2, rounds=1, candidates=16, steps=40, points=5)
    return distillation_targets(params)


def test_path_targets_are_free_curves_between_the_query_ends():
    arrays, metrics = _tiny_targets()
    n = len(arrays["condition_index"])
    assert metrics["queries"] == 12 and metrics["targets"] == n > 0
    assert np.allclose(arrays["targets"][:, 0], arrays["start"])
    assert np.allclose(arrays["targets"][:, -1], arrays["goal"])
    scene = Scene()
    from latentcgan.world.conditions import grid

    by_index = {g.index: g for g in grid()}
    for i in range(n):
        scene.set_condition(by_index[int(arrays["condition_index"][i])].condition)
        assert not scene.collides(arrays["targets"][i]).any()


def test_path_distillation_trains_and_pulls_lines_to_the_targets(tiny_data, tmp_path):
    ds, depth = tiny_data
    arrays, _ = _tiny_targets()
    # one (reused) target curve for every training condition of the dataset: tests the mechanism
    pick = np.arange(len(ds.condition_index)) % len(arrays["condition_index"])
    arrays = {k: v[pick] for k, v in arrays.items()}
    arrays["condition_index"] = np.asarray(ds.condition_index)
    p = dataclasses.replace(PARAMS, lambda_path=10.0, path_batch=16, steps=12)
    data = T.prepare_data(ds, depth, arrays)
    batch = T.sample_batch(data, p, torch.Generator().manual_seed(0))
    assert batch.path_target is not None and batch.path_target.shape[1:] == (5, 6)
    state = T.init_state(MODEL, p, data.depth)
    first = T.train_step(state, batch, p)["loss/path"]
    for _ in range(30):
        last = T.train_step(state, batch, p)["loss/path"]
    assert last < first  # the term is optimised
    with pytest.raises(InputError, match="lambda_path"):
        T.train(MODEL, p, "full", ds, depth, tmp_path / "m.pt", None, tmp_path / "ck.pt")


def test_extension_variants_are_full_plus_their_overrides(tmp_path):
    p = TrainParams(steps=100, ablation_steps=40)
    ext = {"full_pathdistill": {"lambda_path": 100.0}}
    v = T.variant_params(p, "full_pathdistill", ext)
    assert v == dataclasses.replace(p, lambda_path=100.0) and v.steps == 100
    with pytest.raises(InputError, match="full_pathdistill"):
        T.variant_params(p, "nope", ext)
    from latentcgan.config import load_variants

    f = tmp_path / "params.yaml"
    f.write_text("train: {steps: 10}\nvariants:\n  x: {lambda_path: 1.0}\n")
    assert load_variants(f) == {"x": {"lambda_path": 1.0}}
    f.write_text("train: {steps: 10}\nvariants:\n  x: {no_such_key: 1}\n")
    with pytest.raises(InputError, match="no_such_key"):
        load_variants(f)
    f.write_text("train: {steps: 10}\n")
    assert load_variants(f) == {}


def test_the_paper_variants_read_neither_path_targets_nor_the_extension_variants(
    tiny_data, tmp_path
):
    """The weights of full/no_map/no_col depend neither on the path-distillation targets nor on
    the extension variants' params, which is why their train stages do not list
    data/path_targets.npz nor params `variants.*` as deps (dvc.yaml's per-variant foreach)."""
    ds, depth = tiny_data
    arrays, _ = _tiny_targets()
    ext = {"x": {"lambda_path": 1.0, "steps": 3, "model": {"kind": "flow"}}}
    T.train(
        MODEL,
        PARAMS,
        "full",
        ds,
        depth,
        tmp_path / "a.pt",
        None,
        tmp_path / "a.ck",
        path_targets=arrays,
        extensions=ext,
    )
    T.train(MODEL, PARAMS, "full", ds, depth, tmp_path / "b.pt", None, tmp_path / "b.ck")
    assert _weights(tmp_path / "a.pt") == _weights(tmp_path / "b.pt")
