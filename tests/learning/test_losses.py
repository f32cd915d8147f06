"""The four loss terms on hand-made tensors, the per-sample switches, and one optimiser step."""

import math

import torch

from latentcgan.learning import losses


def test_map_loss_is_zero_for_the_identity_and_respects_the_switch():
    theta = torch.rand(8, 6)
    loss, metrics = losses.map_loss(theta, theta.clone())
    assert float(loss) == 0.0 and metrics["loss/map"] == 0.0
    off = theta + 0.5
    w = torch.tensor([1.0, 0, 0, 0, 0, 0, 0, 0])
    loss, _ = losses.map_loss(theta, off, w)
    assert math.isclose(float(loss), 6 * 0.25 / 8, rel_tol=1e-6)  # only sample 0 counts


def test_switch_weights_act_per_sample():
    clearance = torch.tensor([0.02, 0.099, 0.10, 0.3])
    shelf = torch.tensor([True, False, True, False])
    near_ok, col_w = losses.switch_weights(
        clearance, shelf, clearance_switch=0.10, lambda_col=100.0, lambda_col_shelf=1000.0
    )
    assert near_ok.tolist() == [0.0, 0.0, 1.0, 1.0]
    assert col_w.tolist() == [1000.0, 100.0, 1000.0, 100.0]


def test_reconstruction_loss_both_directions_and_switch():
    theta, z = torch.zeros(2, 6), torch.zeros(3, 6)
    theta_rec = torch.tensor([[1.0] + [0] * 5, [2.0] + [0] * 5])
    z_rec = torch.full((3, 6), 0.5)
    loss, m = losses.reconstruction_loss(theta, theta_rec, z, z_rec)
    assert math.isclose(m["loss/rec_theta"], (1 + 4) / 2) and math.isclose(m["loss/rec_z"], 1.5)
    assert math.isclose(float(loss), 2.5 + 1.5)
    _, m = losses.reconstruction_loss(theta, theta_rec, z, z_rec, torch.tensor([0.0, 1.0]))
    assert math.isclose(m["loss/rec_theta"], 4 / 2)  # the near-shelf sample is switched off


def test_discriminator_loss_weights_colliding_samples():
    zero = torch.zeros(4)
    loss0, m0 = losses.discriminator_loss(zero, zero, None, None)
    assert math.isclose(float(loss0), 2 * math.log(2), rel_tol=1e-6) and "loss/col" not in m0
    col = torch.zeros(2)
    loss, m = losses.discriminator_loss(zero, zero, col, torch.tensor([100.0, 1000.0]))
    assert math.isclose(float(loss), 2 * math.log(2) + 550 * math.log(2), rel_tol=1e-5)
    assert math.isclose(m["loss/col"], math.log(2), rel_tol=1e-6)
    # confident, correct D: low loss; colliding postures called free: high loss
    good, _ = losses.discriminator_loss(torch.full((4,), 9.0), torch.full((4,), -9.0), None, None)
    bad, _ = losses.discriminator_loss(
        torch.full((4,), 9.0), torch.full((4,), -9.0), torch.full((2,), 9.0), torch.ones(2)
    )
    assert float(good) < 1e-3 and float(bad) > 8


def test_generator_gan_loss_forms():
    logit = torch.tensor([-3.0, 0.0, 3.0], requires_grad=True)
    ns, _ = losses.generator_gan_loss(logit, "nonsaturating")
    mm, _ = losses.generator_gan_loss(logit, "minimax")
    with torch.no_grad():
        assert math.isclose(float(ns), float(torch.nn.functional.softplus(-logit).mean()))
        assert math.isclose(float(mm), float(-torch.nn.functional.softplus(logit).mean()))
    # the non-saturating gradient does not vanish where D rejects G's sample (logit -3)
    (g_ns,) = torch.autograd.grad(ns, logit, retain_graph=True)
    (g_mm,) = torch.autograd.grad(mm, logit)
    assert abs(float(g_ns[0])) > 5 * abs(float(g_mm[0]))


def test_line_and_classifier_losses():
    loss, m = losses.line_collision_loss(torch.full((5,), -20.0))
    assert float(loss) < 1e-6 and m["train/line_p_collide"] < 1e-6
    loss, m = losses.classifier_loss(torch.tensor([5.0, -5.0]), torch.tensor([True, False]))
    assert m["train/classifier_accuracy"] == 1.0 and float(loss) < 0.01
