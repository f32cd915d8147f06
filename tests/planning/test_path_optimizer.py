"""path_optimizer.optimize_paths on a toy generator (tiny, CPU): it improves, keeps the ends and
the cube, stops on its budget, reverts colliding iterates and rejects bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from latentcgan.errors import InputError
from latentcgan.planning.latent import latent_line, optimize_latent_paths
from latentcgan.planning.path_optimizer import OBJECTIVES, optimize_paths, path_cost


class WavyG(torch.nn.Module):
    """G(z) = z + a sin(w z) per coordinate (kept in [0, 1] by generate_paths' clamp): the
    straight latent line maps to a wavy joint path that smooth latent bends can straighten."""

    def __init__(self, amplitude: float = 0.03, frequency: float = 12.0):
        super().__init__()
        self.amplitude, self.frequency = amplitude, frequency

    def forward_features(self, z, gates, index=None):
        return z + self.amplitude * torch.sin(self.frequency * z)


GATES = [torch.zeros(1, 1)]


def _lines(n: int = 3, steps: int = 40, seed: int = 0) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    zs = torch.as_tensor(rng.uniform(0.2, 0.8, (n, 6)), dtype=torch.float32)
    zg = torch.as_tensor(rng.uniform(0.2, 0.8, (n, 6)), dtype=torch.float32)
    return latent_line(zs, zg, steps)


def _run(objective, **kw):
    line = _lines()
    return line, optimize_paths(WavyG(), GATES, np.zeros(len(line), int), line, objective, **kw)


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_basis_lbfgs_improves_every_path(objective):
    line, r = _run(objective, iterations=30, bases=6)
    assert r.cost.shape == r.cost_before.shape == (3,)
    assert np.all(r.cost < 0.995 * r.cost_before), (r.cost, r.cost_before)
    assert r.history[-1] < r.history[0] and len(r.history) == r.iterations + 1
    assert r.free.all() and not r.reverted.any()


@pytest.mark.parametrize("objective", ["acceleration", "jerk"])
def test_the_basis_is_better_conditioned_than_the_waypoints(objective):
    """On a smooth G, L-BFGS on the waypoints improves every path too, but in the same
    iterations the scaled sine bases remove far more (the reason the basis form is ours)."""
    _, waypoints = _run(objective, form="waypoints", iterations=20, tol=0.0)
    _, basis = _run(objective, iterations=20, tol=0.0)
    assert np.all(waypoints.cost < waypoints.cost_before)
    assert np.all(basis.cost < 0.7 * waypoints.cost)


@pytest.mark.parametrize("objective", ["acceleration", "jerk"])
def test_basis_then_waypoints_is_no_worse_than_the_basis(objective):
    _, basis = _run(objective, iterations=20, tol=0.0)
    line, both = _run(objective, form="basis+waypoints", iterations=20, tol=0.0)
    assert np.all(both.cost <= basis.cost * (1 + 1e-6)) and np.any(both.cost < basis.cost)
    assert np.array_equal(both.latent_path[:, [0, -1]], line[:, [0, -1]].double().numpy())
    assert len(both.history) == both.iterations + 1


def test_ends_fixed_latents_in_cube_and_joint_path_is_g_of_latent():
    line, r = _run("jerk", iterations=15)
    assert np.array_equal(r.latent_path[:, [0, -1]], line[:, [0, -1]].double().numpy())
    assert r.latent_path.min() >= 0.0 and r.latent_path.max() <= 1.0
    z = torch.as_tensor(r.latent_path, dtype=torch.float32)
    from latentcgan.planning.latent import generate_paths

    theta = generate_paths(WavyG(), z, GATES, torch.zeros(3, dtype=torch.long))
    assert np.allclose(r.joint_path, theta.double().numpy(), atol=1e-5)
    recomputed = path_cost("jerk", torch.as_tensor(r.joint_path, dtype=torch.float32))
    assert np.allclose(r.cost, recomputed.double().numpy(), rtol=1e-3)


@pytest.mark.parametrize("method", ["lbfgs", "adam"])
def test_tiny_budget_stops_before_the_iterations(method):
    _, full = _run(
        "velocity", iterations=25, tol=0.0, method=method, lr=1.0 if method == "lbfgs" else 0.02
    )
    _, r = _run("velocity", iterations=25, tol=0.0, budget_s=1e-4, method=method)
    assert full.iterations == 25
    assert r.iterations < 25 and not r.converged
    assert np.all(r.cost <= r.cost_before)


def test_paper_form_is_optimize_latent_paths():
    line = _lines()
    index = np.zeros(len(line), int)
    r = optimize_paths(
        WavyG(), GATES, index, line, "acceleration", form="waypoints", method="adam",
        iterations=12, lr=3e-3,
    )  # fmt: skip
    ref = optimize_latent_paths(WavyG(), GATES, index, line, "acceleration", 12, 3e-3)
    assert np.allclose(r.latent_path, ref.latent_path) and r.iterations == 12
    assert np.allclose(r.cost, ref.cost) and np.all(r.cost <= r.cost_before)


def test_groups_of_paths_are_optimised_each_on_their_own():
    """More paths than path_optimizer.GROUP: each group gets its own L-BFGS, stitched back in
    order, the same as optimising the groups one by one."""
    from latentcgan.planning.path_optimizer import GROUP

    line = _lines(n=2 * GROUP + 1)
    index = np.zeros(len(line), int)
    whole = optimize_paths(WavyG(), GATES, index, line, "jerk", iterations=10)
    for lo in range(0, len(line), GROUP):
        part = optimize_paths(
            WavyG(), GATES, index[lo : lo + GROUP], line[lo : lo + GROUP], "jerk", iterations=10
        )
        np.testing.assert_allclose(whole.latent_path[lo : lo + GROUP], part.latent_path, atol=1e-6)


@pytest.mark.parametrize("n", [3, 7])
def test_colliding_final_iterate_reverts_to_a_free_one(n):
    line = _lines(n=n)
    index = np.zeros(len(line), int)
    start = optimize_paths(WavyG(), GATES, index, line, "velocity", iterations=0)
    initial = start.joint_path
    final = optimize_paths(WavyG(), GATES, index, line, "velocity", iterations=30)
    moved = np.abs(final.joint_path - initial).max(axis=(1, 2))
    radius = 0.5 * moved  # the final iterates "collide": they left a ball around the start
    seen = []

    def verify(paths, rows):  # per path: free while within its radius of its own start
        seen.append(np.asarray(rows).copy())
        dist = np.abs(paths - initial[rows]).max(axis=(1, 2))
        return dist <= radius[rows]

    def verify_batch(paths):  # the same check without ``rows``: always the whole batch
        assert len(paths) == len(line)
        return verify(paths, np.arange(len(paths)))

    for check in (verify, verify_batch):
        seen.clear()
        r = optimize_paths(WavyG(), GATES, index, line, "velocity", iterations=30, verify=check)
        assert r.free.all() and r.reverted.all()
        assert np.all(r.cost <= r.cost_before)
        assert np.all(np.abs(r.joint_path - initial).max(axis=(1, 2)) <= radius + 1e-9)
        assert (r.cost < r.cost_before).any()  # an earlier iterate kept some of the improvement
        assert len(seen) >= 2
    never = optimize_paths(
        WavyG(), GATES, index, line, "velocity", iterations=10,
        verify=lambda p: np.zeros(len(p), bool),
    )  # fmt: skip
    assert not never.free.any() and not never.reverted.any()


def test_user_callable_converges():
    target = torch.tensor(0.1)

    def low_wrist(theta):  # keep joint 5 near a value along the path, smoothly
        v = theta[1:] - theta[:-1]
        return ((theta[:, 4] - target) ** 2).sum() + 10.0 * (v**2).sum()

    _, r = _run(low_wrist, iterations=60, tol=1e-4)
    assert r.converged and r.iterations < 60
    assert np.all(r.cost < 0.9 * r.cost_before)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"objective": "speed"}, "objective 'speed'"),
        ({"form": "spline"}, "form 'spline'"),
        ({"method": "sgd"}, "method 'sgd'"),
        ({"iterations": -1}, "iterations=-1"),
        ({"budget_s": 0.0}, "budget_s=0.0"),
        ({"budget_s": -1.0}, "budget_s=-1.0"),
        ({"bases": 0}, "bases=0"),
        ({"lr": 0.0}, "lr=0.0"),
        ({"collision_weight": 1.0}, "discriminator"),
    ],
)
def test_bad_input_raises_input_error(kw, match):
    args = {"objective": "velocity", **kw}
    line = _lines()
    with pytest.raises(InputError, match=match):
        optimize_paths(WavyG(), GATES, np.zeros(3, int), line, args.pop("objective"), **args)


def test_bad_latent_shape_raises_input_error():
    with pytest.raises(InputError, match="latent paths"):
        optimize_paths(WavyG(), GATES, np.zeros(3, int), np.zeros((3, 40, 5)), "velocity")
