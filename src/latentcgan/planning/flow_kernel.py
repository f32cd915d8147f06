"""The flow's G and E at one condition as a few plain tensor operations (issue 23, item 3).

The planning variant's G is zuko's coupling spline flow (``models.FlowGenerator``: couplings of
``MaskedAutoregressiveTransform`` with ``MonotonicRQSTransform`` splines, ``passes=2``) and E is
its exact inverse. Evaluated through zuko, every call builds a transform object per coupling,
runs each hyper network on the input concatenated with the condition, and E runs every hyper
network twice (zuko's two-pass inverse, the first pass on zeros); at the planner's batch sizes
that Python and tensor set-up is nearly all of E's and G's cost.

At a fixed condition much of it is constant. In a 2-pass coupling the first half ``a`` of the
coordinates is moved by splines that see the condition alone, and half of every hyper network's
hidden units see the condition alone too. :func:`flow_kernel` evaluates those once (zuko's own
network on zeros and the context) and keeps: the ``a`` splines' knot tables, and the hyper
network reduced to the units that see ``x_a``, with the constant units folded into the biases.
A call is then, per coupling, three small matrix products, the ``b`` splines' tables and the
spline formulas (zuko's, term by term). The same function as zuko's to float32 rounding (the
folded sums add in another order: ~1e-7 in the cube); ``tests/planning/test_flow_kernel.py``.
No gradient: the optimiser keeps zuko's path. Anything else than that structure: ``None``
(callers keep zuko).

E runs on two postures per query (start and goal), where a tensor operation's fixed cost is all
of it: :meth:`FlowKernel.encode_array` is the same inverse in NumPy, in float64 on the folded
constants' exact values (:class:`InverseArrays`), so it is zuko's E to float64 rounding, and
cheaper than the tensor kernel at that size (``benchmarks/candidate_cost.py``; issue 23, session
15). G keeps the tensor kernel: at 200 postures and more NumPy's gathers cost more than torch's.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F


@dataclass(frozen=True)
class Coupling:
    """One coupling at one condition: ``y_a = s_a(x_a)``, ``y_b = s_b(x_b | x_a)``."""

    a: slice
    """The coordinates whose splines see the condition alone."""
    b: slice
    """The coordinates whose splines also see ``x_a``."""
    table_a: torch.Tensor
    """(|a|, 3 (bins + 1)) knots of the ``a`` splines: horizontal, vertical, derivatives."""
    layers: tuple[tuple[torch.Tensor, torch.Tensor], ...]
    """(weight, bias) of the hyper network's units that see ``x_a``, constants folded in; the
    last gives the ``b`` splines' raw parameters (|b| x (3 bins - 1))."""
    bins: int
    bound: float
    log_slope: float
    offsets: torch.Tensor
    """(6,) where a bin's knots sit in a table row (:func:`_offsets`), made once."""
    seq_a: torch.Tensor
    """``table_a``'s vertical knots (|a|, bins + 1), contiguous: what the inverse searches (the
    forward searches ``table_a`` repeated per row with the ``b`` tables: :func:`_forward`)."""


@dataclass(frozen=True)
class InverseArrays:
    """One coupling at one condition as float64 NumPy arrays, for :func:`_inverse_array`."""

    a: slice
    b: slice
    table_a: np.ndarray
    """(|a|, 3 (bins + 1)) the ``a`` splines' knots."""
    seq_a: np.ndarray
    """(|a|, bins + 1) their vertical knots (what the inverse searches)."""
    layers: tuple[tuple[np.ndarray, np.ndarray], ...]
    """(weight transposed (in, out), bias (out,)) of the reduced hyper network."""
    bins: int
    bound: float
    log_slope: float
    offsets: np.ndarray
    columns: np.ndarray
    """(|a|, 1) column indices for the shared table's gather."""


@dataclass(frozen=True)
class FlowKernel:
    """G and E of a ``FlowGenerator`` at one condition (see the module doc)."""

    couplings: tuple[Coupling, ...]
    bound: float
    """``FlowGenerator.BOUND``: the cube [0, 1] is mapped onto [-bound, bound]."""
    arrays: tuple[InverseArrays, ...] = ()
    """The couplings for :meth:`encode_array` (float64, exact constants)."""

    def generate(self, z: torch.Tensor) -> torch.Tensor:
        """G(z, c) (N, 6) in the scaled joint cube for latents z (N, 6): ``forward_features``."""
        u = self.bound * (2.0 * z - 1.0)
        for c in self.couplings:
            u = _forward(c, u)
        return 0.5 * (u / self.bound + 1.0)

    def forward_features(self, z: torch.Tensor, gates=None, index=None) -> torch.Tensor:
        """:meth:`generate` under the ``FlowGenerator`` signature (``latent.generate_paths``):
        the kernel's own condition, so ``gates`` and ``index`` are not read."""
        return self.generate(z)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """E(x, c) = G^-1 (N, 6) for scaled postures x (N, 6): ``inverse_features``."""
        u = self.bound * (2.0 * x - 1.0)
        for c in reversed(self.couplings):
            u = _inverse(c, u)
        return 0.5 * (u / self.bound + 1.0)

    def encode_array(self, x: np.ndarray) -> np.ndarray:
        """E(x, c) (N, 6) float64 for scaled postures x (N, 6): :meth:`encode` in NumPy on the
        exact constants (zuko's E to float64 rounding; the planner's E of start and goal)."""
        u = self.bound * (2.0 * np.asarray(x, dtype=np.float64) - 1.0)
        for c in reversed(self.arrays):
            u = _inverse_array(c, u)
        return 0.5 * (u / self.bound + 1.0)


def flow_kernel(generator: torch.nn.Module, gates: list[torch.Tensor]) -> FlowKernel | None:
    """The kernel of ``generator`` (a ``models.FlowGenerator``) at the condition whose features
    ``gates`` are (``condition_gates``: one (1, context) tensor); None for any other network or
    structure. What does not depend on the condition (the structure checks, the masked weights
    in float64 and the kernel's dtype) is made once per generator and weight version and kept
    (:data:`_STRUCTURES`); a call then only evaluates the constant units at this condition."""
    transform = getattr(generator, "transform", None)
    bound = getattr(generator, "BOUND", None)
    if transform is None or bound is None or len(gates) != 1 or gates[0].shape[0] != 1:
        return None
    context = gates[0]
    structures = _structures(generator, float(bound), context.dtype, context.device)
    if structures is None:
        return None
    with torch.no_grad():
        made = [_at_condition(st, context) for st in structures]
    return FlowKernel(tuple(m[0] for m in made), float(bound), tuple(m[1] for m in made))


@dataclass(frozen=True)
class _Layer:
    """One linear layer of a coupling's hyper network, split by what sees x (condition-free)."""

    w: torch.Tensor  # (out, in) masked weight, float64
    b: torch.Tensor  # (out,) float64
    unseen: torch.Tensor  # (in,) bool: the inputs that do not see x (the constant ones)
    # below, ``depends`` (built with the structure, not kept): the (out,) units that see x
    constant_w: torch.Tensor  # w[depends][:, unseen], float64
    bias_of: torch.Tensor  # b[depends], float64
    weight: torch.Tensor  # w[depends][:, cols] in the kernel's dtype, contiguous
    weight_t64: np.ndarray  # w[depends][:, cols] transposed (in, out), float64
    relu: bool


@dataclass(frozen=True)
class _Structure:
    """One coupling's condition-free part (see :func:`_structure`)."""

    features: int
    total: int
    a: list[int]
    a_slice: slice
    b_slice: slice
    bins: int
    bound: float
    log_slope: float
    layers: tuple[_Layer, ...]
    offsets: torch.Tensor
    offsets_np: np.ndarray
    columns: np.ndarray


#: generator -> ((weight versions, dtype, device), its couplings' structures or None)
_STRUCTURES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _structures(generator, bound: float, dtype, device) -> tuple[_Structure, ...] | None:
    key = (tuple(int(t._version) for t in generator.state_dict().values()), dtype, device)
    kept = _STRUCTURES.get(generator)
    if kept is not None and kept[0] == key:
        return kept[1]
    made = _build_structures(generator.transform, bound, dtype, device)
    _STRUCTURES[generator] = (key, made)
    return made


def _build_structures(transform, bound: float, dtype, device) -> tuple[_Structure, ...] | None:
    try:
        from zuko.flows.autoregressive import MaskedAutoregressiveTransform
        from zuko.nn import MaskedLinear
        from zuko.transforms import MonotonicRQSTransform
    except ImportError:
        return None
    out = []
    with torch.no_grad():
        for t in getattr(transform, "transforms", ()):
            univariate = getattr(t, "univariate", None)
            if not isinstance(t, MaskedAutoregressiveTransform) or t.passes != 2:
                return None
            if getattr(univariate, "func", None) is not MonotonicRQSTransform:
                return None
            layers = list(t.hyper)
            linears = layers[::2]
            if not all(isinstance(m, MaskedLinear) for m in linears) or not all(
                isinstance(m, torch.nn.ReLU) for m in layers[1::2]
            ):
                return None
            st = _structure(t, linears, dict(univariate.keywords), bound, dtype, device)
            if st is None:
                return None
            out.append(st)
    return tuple(out) or None


def _structure(t, linears, keywords: dict, bound: float, dtype, device) -> _Structure | None:
    """A coupling's condition-free part: which coordinates and units see x, the reduced
    weights (float64, and in ``dtype`` for the kernel); None for another structure."""
    features = int(t.order.numel())
    group = t.order.tolist()  # 0: the splines see the condition alone, 1: also x_a
    a = [i for i in range(features) if group[i] == 0]
    b = [i for i in range(features) if group[i] == 1]
    if not a or not b or a != list(range(a[0], a[-1] + 1)) or b != list(range(b[0], b[-1] + 1)):
        return None
    total = t.total
    if [tuple(s) for s in t.shapes] != [(total // 3 + 1,), (total // 3 + 1,), (total // 3,)]:
        return None
    bins = total // 3 + 1
    if keywords.keys() - {"slope", "bound"} or keywords.get("bound", 5.0) != bound:
        return None
    log_slope = math.log(keywords.get("slope", 1e-3))
    if linears[0].mask[:, b].any():
        return None  # x_b must reach nothing in its own coupling
    seen = torch.zeros(linears[0].weight.shape[1], dtype=torch.bool, device=device)
    seen[:features] = True  # the inputs (then units) that see x
    layers = []
    for i, lin in enumerate(linears):
        w, b64 = (lin.mask * lin.weight).detach().double(), lin.bias.detach().double()
        depends = lin.mask[:, seen].any(dim=1)
        cols = seen.clone()
        if i == 0:
            cols[b] = False  # the reduced network reads x_a alone
        rows_of = w[depends]
        w64 = rows_of[:, cols]  # the weights as they are (float64; the kernel's: dtype)
        layers.append(
            _Layer(
                w=w,
                b=b64,
                unseen=~seen,
                constant_w=rows_of[:, ~seen],
                bias_of=b64[depends],
                weight=w64.to(dtype).contiguous(),
                weight_t64=w64.T.contiguous().cpu().numpy(),
                relu=i < len(linears) - 1,
            )
        )
        seen = depends
    # output rows: feature-major, ``total`` parameters each; those of b see x_a, those of a not
    rows = seen.reshape(features, total)
    if not (rows[b].all() and not rows[a].any()):
        return None
    offsets = _offsets(bins, device)
    return _Structure(
        features=features,
        total=total,
        a=a,
        a_slice=slice(a[0], a[-1] + 1),
        b_slice=slice(b[0], b[-1] + 1),
        bins=bins,
        bound=bound,
        log_slope=log_slope,
        layers=tuple(layers),
        offsets=offsets,
        offsets_np=offsets.cpu().numpy(),
        columns=np.arange(len(a))[:, None],
    )


def _at_condition(st: _Structure, context: torch.Tensor) -> tuple[Coupling, InverseArrays]:
    """One coupling at the condition ``context`` (1, context width): zuko's network on
    (x = 0, c), exact for every unit that does not see x; in float64, so that the folded
    constants are the float32 rounding of their exact values."""
    dtype = context.dtype
    zeros = torch.zeros(1, st.features, dtype=torch.float64, device=context.device)
    h = torch.cat([zeros, context.double()], dim=1)
    reduced, exact = [], []
    for layer in st.layers:
        bias = h[0, layer.unseen] @ layer.constant_w.T + layer.bias_of  # the constant units
        out = F.linear(h, layer.w, layer.b)
        h = out.relu() if layer.relu else out
        reduced.append((layer.weight, bias[None].to(dtype).contiguous()))
        exact.append((layer.weight_t64, bias.cpu().numpy()))
    phi_a = h[0].reshape(st.features, st.total)[st.a]  # (|a|, total) constant
    table_a64 = _table(phi_a, st.bins, st.bound, st.log_slope)  # (|a|, 3 (bins + 1)), float64
    table_a = table_a64.to(dtype)
    n = st.bins + 1
    table_np = table_a64.cpu().numpy()
    arrays = InverseArrays(
        st.a_slice,
        st.b_slice,
        table_np,
        np.ascontiguousarray(table_np[:, n : 2 * n]),
        tuple(exact),
        st.bins,
        st.bound,
        st.log_slope,
        st.offsets_np,
        st.columns,
    )
    coupling = Coupling(
        st.a_slice,
        st.b_slice,
        table_a,
        tuple(reduced),
        st.bins,
        st.bound,
        st.log_slope,
        st.offsets,
        table_a[:, n : 2 * n].contiguous(),
    )
    return coupling, arrays


def _table(phi: torch.Tensor, bins: int, bound: float, log_slope: float) -> torch.Tensor:
    """(..., f, 3 (bins + 1)) knots (horizontal, vertical, derivatives) from raw spline
    parameters (..., f, 3 bins - 1), as zuko's ``MonotonicRQSTransform.__init__`` computes them
    (widths and heights side by side: the same operations on both)."""
    wh, derivatives = phi[..., : 2 * bins], phi[..., 2 * bins :]
    wh = wh / (1 + abs(wh * (2 / log_slope)))
    derivatives = derivatives / (1 + abs(derivatives * (1 / log_slope)))
    wh = F.pad(F.softmax(wh.unflatten(-1, (2, bins)), dim=-1), (1, 0), value=0)
    knots = torch.cumsum(wh, dim=-1) * (2 * bound) - bound  # (..., f, 2, bins + 1)
    derivatives = torch.exp(F.pad(derivatives, (1, 1), value=0))
    return torch.cat((knots.flatten(-2), derivatives), dim=-1)


def _offsets(bins: int, device) -> torch.Tensor:
    """Where a bin's six knots (x0, x1, y0, y1, d0, d1) sit in a row of a knot table."""
    n = bins + 1
    return torch.tensor([0, 1, n, n + 1, 2 * n, 2 * n + 1], device=device)


def _spline(
    table: torch.Tensor,
    x: torch.Tensor,
    bins: int,
    inverse: bool,
    offsets: torch.Tensor,
    seq: torch.Tensor | None = None,
) -> torch.Tensor:
    """zuko's ``MonotonicRQSTransform._call`` (``_inverse``) of x (R, C) under knot tables
    (R, C, 3 (bins + 1)) or, for one table per column, (C, 3 (bins + 1)); ``seq``: that shared
    table's searched knots (its vertical row: only :func:`_inverse` uses a shared table), kept
    contiguous with the coupling (``Coupling.seq_a``), required with a shared table.

    zuko's formulas with their common terms computed once (the planner's batches are small, so
    a call costs about its number of tensor operations)."""
    n = bins + 1
    row = 1 if inverse else 0
    shared = table.dim() == 2
    if shared:  # column-major: x.T (C, R) against the (C, .) tables
        if seq is None:
            raise ValueError("a shared knot table needs its searched knots (Coupling.seq_a)")
        x = x.T.contiguous()
        k = torch.searchsorted(seq, x) - 1  # (C, R): zuko's sum(seq < x) - 1
    else:
        seq = table[..., row * n : (row + 1) * n].contiguous()
        k = torch.searchsorted(seq, x.contiguous()[..., None]).squeeze(-1) - 1
    inside = k.clamp(0, bins - 1)  # zuko: k % bins; the same knots wherever k is a bin
    mask = inside == k
    index = inside[..., None] + offsets
    if shared:
        knots = table.gather(1, index.flatten(1)).unflatten(1, (-1, 6))
    else:
        knots = table.gather(-1, index)
    x0, x1, y0, y1, d0, d1 = knots.unbind(-1)
    dx, dy = x1 - x0, y1 - y0
    s = dy / dx
    if inverse:
        y_ = x - y0  # zuko: mask * (y - y0); where mask fails the result is y itself
        e = y_ * (d0 + d1 - 2 * s)
        a = dy * (s - d0) + e
        b = dy * d0 - e
        c = s * y_  # zuko's c = -s y_, with its signs folded into the root below
        z = 2 * c / (b + (b * b + 4 * a * c).sqrt())
        out = x0 + z * dx
    else:
        z = (x - x0) / dx  # zuko: mask * (x - x0) / ...; likewise
        w = z * (1 - z)
        out = y0 + dy * (s * z * z + d0 * w) / (s + (d0 + d1 - 2 * s) * w)
    out = torch.where(mask, out, x)
    return out.T if shared else out


def _table_b(c: Coupling, xa: torch.Tensor) -> torch.Tensor:
    h = xa
    last = len(c.layers) - 1
    for i, (w, bias) in enumerate(c.layers):
        h = torch.addmm(bias, h, w.T)
        if i < last:
            h = h.relu_()
    return _table(h.unflatten(-1, (-1, 3 * c.bins - 1)), c.bins, c.bound, c.log_slope)


def _join(c: Coupling, ya: torch.Tensor, yb: torch.Tensor) -> torch.Tensor:
    return torch.cat((ya, yb) if c.a.start == 0 else (yb, ya), dim=1)


def _forward(c: Coupling, x: torch.Tensor) -> torch.Tensor:
    """Both halves in one spline call: forward, ``y_b`` needs ``x_a`` (given), not ``y_a``, so
    the ``a`` table, repeated per row, joins the rows' ``b`` tables (the same knots and
    formulas element by element, so the same bits as two calls; ~half the tensor operations:
    G ~0.87 x the time at 200 postures)."""
    table_b = _table_b(c, x[:, c.a])  # (R, |b|, 3 (bins + 1))
    table_a = c.table_a.expand(len(x), -1, -1)
    table = torch.cat((table_a, table_b) if c.a.start == 0 else (table_b, table_a), dim=1)
    return _spline(table, x, c.bins, False, c.offsets)


def _inverse(c: Coupling, y: torch.Tensor) -> torch.Tensor:
    xa = _spline(c.table_a, y[:, c.a], c.bins, True, c.offsets, c.seq_a)
    xb = _spline(_table_b(c, xa), y[:, c.b], c.bins, True, c.offsets)
    return _join(c, xa, xb)


# ------------------------------------------------------------------------- E in NumPy (float64)
def _table_array(phi: np.ndarray, bins: int, bound: float, log_slope: float) -> np.ndarray:
    """:func:`_table` in NumPy: (..., f, 3 (bins + 1)) knots from (..., f, 3 bins - 1)."""
    wh, derivatives = phi[..., : 2 * bins], phi[..., 2 * bins :]
    wh = wh / (1 + np.abs(wh * (2 / log_slope)))
    derivatives = derivatives / (1 + np.abs(derivatives * (1 / log_slope)))
    wh = wh.reshape(*wh.shape[:-1], 2, bins)
    e = np.exp(wh - wh.max(axis=-1, keepdims=True))  # softmax, as torch's: max subtracted
    knots = np.zeros((*wh.shape[:-1], bins + 1))
    np.cumsum(e / e.sum(axis=-1, keepdims=True), axis=-1, out=knots[..., 1:])
    knots = knots * (2 * bound) - bound  # (..., f, 2, bins + 1)
    slopes = np.ones((*derivatives.shape[:-1], bins + 1))
    slopes[..., 1:-1] = np.exp(derivatives)
    return np.concatenate((knots.reshape(*knots.shape[:-2], -1), slopes), axis=-1)


def _spline_inverse_array(
    c: InverseArrays, table: np.ndarray, y: np.ndarray, seq: np.ndarray | None = None
) -> np.ndarray:
    """:func:`_spline`'s inverse in NumPy: y (R, C) under tables (R, C, 3 (bins + 1)) or the
    shared (C, 3 (bins + 1)) with its searched knots ``seq`` (C, bins + 1). Written for a few
    rows: flat gathers, no axis juggling (each NumPy call costs ~1 us here)."""
    n = c.bins + 1
    r, cols = y.shape
    if seq is None:
        seq = table[..., n : 2 * n]
    k = (seq < y[..., None]).sum(axis=-1) - 1  # (R, C): zuko's sum(seq < y) - 1
    inside = np.minimum(np.maximum(k, 0), c.bins - 1)
    if table.ndim == 2:  # shared: row j of the table for column j
        index = (np.arange(cols) * (3 * n) + inside)[..., None] + c.offsets
    else:
        index = (np.arange(r * cols).reshape(r, cols) * (3 * n) + inside)[..., None] + c.offsets
    knots = table.reshape(-1)[index]  # (R, C, 6)
    x0, x1, y0, y1, d0, d1 = (knots[..., j] for j in range(6))
    dx, dy = x1 - x0, y1 - y0
    s = dy / dx
    y_ = y - y0
    e = y_ * (d0 + d1 - 2 * s)
    a = dy * (s - d0) + e
    b = dy * d0 - e
    q = s * y_
    out = x0 + 2 * q / (b + np.sqrt(b * b + 4 * a * q)) * dx
    return np.where(inside == k, out, y)


def _inverse_array(c: InverseArrays, y: np.ndarray) -> np.ndarray:
    xa = _spline_inverse_array(c, c.table_a, y[:, c.a], c.seq_a)
    h = xa
    last = len(c.layers) - 1
    for i, (w, bias) in enumerate(c.layers):
        h = h @ w + bias
        if i < last:
            np.maximum(h, 0.0, out=h)
    table_b = _table_array(h.reshape(len(h), -1, 3 * c.bins - 1), c.bins, c.bound, c.log_slope)
    xb = _spline_inverse_array(c, table_b, y[:, c.b])
    return np.concatenate((xa, xb) if c.a.start == 0 else (xb, xa), axis=1)
