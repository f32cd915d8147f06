"""planning.flow_kernel: the flow's G and E at one condition as plain tensor operations give
zuko's values (to float32 rounding), and the planner uses them only for a flow model."""

import copy

import numpy as np
import pytest
import torch

from latentcgan.config import ModelParams
from latentcgan.learning.models import FlowEncoder, build_model
from latentcgan.motion.planner import Planner
from latentcgan.planning.flow_kernel import flow_kernel
from latentcgan.planning.latent import condition_gates
from latentcgan.world.scene import scale_joints

FLOW = ModelParams(
    conv_channels=(2,) * 5,
    obs_width=8,
    kind="flow",
    flow_transforms=3,
    flow_bins=4,
    flow_hidden=(8, 8),
    flow_context=4,
)


def _flow_model(seed=0):
    """A tiny flow model whose couplings are far from the identity (random hyper networks)."""
    m = build_model(FLOW, seed=seed)
    with torch.no_grad():
        gen = torch.Generator().manual_seed(seed)
        for p in m.generator.parameters():
            p.add_(0.5 * torch.randn(p.shape, generator=gen))
    m.generator.eval()
    return m


def _codes(n=400):
    z = torch.rand(n, 6, generator=torch.Generator().manual_seed(3))
    z[:2] = torch.tensor([[0.0] * 6, [1.0] * 6])  # the cube's corners: spline bound, identity
    return z


def test_the_kernel_gives_zukos_g_and_e_to_float32_rounding():
    m = _flow_model()
    g, e = m.generator, m.encoder
    depth = np.random.default_rng(0).random((60, 80)).astype(np.float32)
    gates = condition_gates(g, depth)
    kernel = flow_kernel(g, gates)
    assert kernel is not None and len(kernel.couplings) == FLOW.flow_transforms
    z = _codes()
    idx = torch.zeros(len(z), dtype=torch.long)
    g64 = copy.deepcopy(g).double()
    gates64 = condition_gates(g64, depth)
    with torch.no_grad():
        exact_g = g64.forward_features(z.double(), gates64, idx)
        exact_e = FlowEncoder(g64).forward_features(z.double(), gates64, idx)
        zuko_g, zuko_e = g.forward_features(z, gates, idx), e.forward_features(z, gates, idx)
        ours_g, ours_e = kernel.generate(z), kernel.encode(z)
    assert (zuko_g - z).abs().max() > 0.05  # not the identity: the test sees the splines
    for ours, zuko, exact in ((ours_g, zuko_g, exact_g), (ours_e, zuko_e, exact_e)):
        assert (ours - zuko).abs().max() < 1e-4  # float32: the folded sums round otherwise
        assert (ours.double() - exact).abs().max() < 1e-4
    # in float64 the rewriting is exact: the same function as zuko's to float64 rounding
    kernel64 = flow_kernel(g64, gates64)
    with torch.no_grad():
        assert (kernel64.generate(z.double()) - exact_g).abs().max() < 1e-10
        assert (kernel64.encode(z.double()) - exact_e).abs().max() < 1e-10
    # E in NumPy (the planner's E of start and goal) runs in float64 on the folded constants'
    # exact values: zuko's E to float64 rounding when the context is the float64 one, and
    # within float32 rounding of it from the float32 context
    exact_np = exact_e.numpy()
    assert np.abs(kernel64.encode_array(z.double().numpy()) - exact_np).max() < 1e-10
    assert np.abs(kernel.encode_array(z.numpy()) - exact_np).max() < 1e-4
    assert np.abs(kernel.encode_array(z.numpy()[:2]) - exact_np[:2]).max() < 1e-4  # 2 rows


def test_the_planner_uses_the_kernel_for_a_flow_model_alone():
    m = _flow_model(1)
    depth = np.random.default_rng(1).random((60, 80)).astype(np.float32)
    fast, slow = Planner(m), Planner(m)
    slow.use_flow_kernel = False
    for p in (fast, slow):
        p.set_condition(depth=depth)
    assert fast._kernel is not None and slow._kernel is None
    start = np.array([0.3, -1.2, 1.0, -1.4, -1.5, 0.2])
    goal = np.array([-0.6, -1.6, 1.5, -1.2, -1.6, 0.9])
    z_fast, z_slow = fast.encode(start, goal), slow.encode(start, goal)
    assert torch.allclose(z_fast, z_slow, atol=1e-5) and not z_fast.requires_grad
    assert z_fast.dtype == torch.float32 and z_fast.shape == (2, 6)
    # the planner's E is the kernel's NumPy inverse
    x = scale_joints(np.stack([start, goal]))
    expected = np.clip(fast._kernel.encode_array(x), 0.0, 1.0).astype(np.float32)
    assert np.array_equal(z_fast.numpy(), expected)
    latent = torch.rand(3, 5, 6, generator=torch.Generator().manual_seed(0))
    np.testing.assert_allclose(fast.generate(latent), slow.generate(latent), atol=1e-4)
    mlp = build_model(ModelParams(trunk=(8,) * 7, conv_channels=(2,) * 5, obs_width=8), seed=0)
    assert flow_kernel(mlp.generator, condition_gates(mlp.generator, depth)) is None
    two = condition_gates(m.generator, np.stack([depth, depth]))  # two conditions: not one
    assert flow_kernel(m.generator, two) is None


def test_the_forward_in_one_spline_call_gives_the_two_calls_bits():
    """``_forward`` joins the ``a`` table to the rows' ``b`` tables: the same knots and formulas
    element by element as the shared ``a`` call beside the per-row ``b`` call."""
    from latentcgan.planning import flow_kernel as fk

    m = _flow_model(2)
    depth = np.random.default_rng(2).random((60, 80)).astype(np.float32)
    kernel = flow_kernel(m.generator, condition_gates(m.generator, depth))
    u = kernel.bound * (2.0 * _codes() - 1.0)
    with torch.no_grad():
        for c in kernel.couplings:
            xa = u[:, c.a]
            n = c.bins + 1
            shared = c.table_a[:, :n].contiguous()  # the horizontal knots the forward searches
            ya = fk._spline(c.table_a, xa, c.bins, False, c.offsets, shared)
            yb = fk._spline(fk._table_b(c, xa), u[:, c.b], c.bins, False, c.offsets)
            two = fk._join(c, ya, yb)
            one = fk._forward(c, u)
            assert torch.equal(one, two) and (one - u).abs().max() > 0.01
            u = one
        with torch.no_grad(), pytest.raises(ValueError, match="searched knots"):
            c = kernel.couplings[0]
            fk._spline(c.table_a, u[:, c.a], c.bins, True, c.offsets)
