"""The cGAN's three networks G, E, D (paper, network-design table) and the saved model.

Each network has its own condition branch: five 3x3 convs (BN + LeakyReLU, avg-pool after the
2nd, 4th and 5th: 60x80 -> 7x10) -> FC_obs-0 (1120 -> 1024, BN + LeakyReLU) -> three heads
FC_obs-1..3 (BN + LeakyReLU) whose outputs multiply the outputs of trunk layers 3, 4 and 5.
The trunk is 6 -> 256 -> 512 -> 1024 -> ... -> out, spectral norm on layers 2..7.

Condition features are computed once per distinct condition image in a batch and broadcast to
the samples with an index: ``forward(x (B, 6), depth (K, 1, 60, 80), index (B,) | None)``.

:class:`LatentModel` wraps the three networks with numpy helpers in radians (``encode``,
``generate``, ``discriminator_logit``); :func:`save_model` / :func:`load_model` write and read the
self-describing checkpoint ``models/<variant>/model.pt``.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn.utils.parametrizations import spectral_norm

from latentcgan.config import ModelParams, from_mapping, to_dict
from latentcgan.errors import InputError
from latentcgan.world.scene import scale_joints, unscale_joints

DEPTH_SHAPE = (60, 80)
#: Format tag of ``model.pt``; bump when the layout changes.
CHECKPOINT_FORMAT = "latentcgan-model/1"


class ConditionFeatures(nn.Module):
    """Depth image (K, 1, 60, 80) -> three gates (K, w3), (K, w4), (K, w5) (FC_obs-1..3)."""

    def __init__(self, params: ModelParams, gate_widths: tuple[int, int, int]):
        super().__init__()
        slope = params.negative_slope
        c = params.conv_channels
        norm2d = nn.BatchNorm2d if params.batch_norm else (lambda n: nn.Identity())
        norm1d = nn.BatchNorm1d if params.batch_norm else (lambda n: nn.Identity())
        layers: list[nn.Module] = []
        cin = 1
        for n, cout in enumerate(c):
            layers += [nn.Conv2d(cin, cout, 3, padding=1), norm2d(cout), nn.LeakyReLU(slope)]
            if n in (1, 3, 4):
                layers.append(nn.AvgPool2d(2))
            cin = cout
        self.conv = nn.Sequential(*layers)
        flat = c[-1] * (DEPTH_SHAPE[0] // 8) * (DEPTH_SHAPE[1] // 8)  # 16 * 7 * 10 = 1120
        self.fc_obs0 = nn.Sequential(
            nn.Linear(flat, params.obs_width), norm1d(params.obs_width), nn.LeakyReLU(slope)
        )
        self.heads = nn.ModuleList(
            nn.Sequential(nn.Linear(params.obs_width, w), norm1d(w), nn.LeakyReLU(slope))
            for w in gate_widths
        )
        # Gates start near 1 (shift 1 before the LeakyReLU), so that at init the three products
        # pass the trunk's signal through instead of shrinking it ~0.25^3 (the paper gives no
        # initialisation; the architecture is unchanged).
        for head in self.heads:
            nn.init.ones_(head[1].bias if params.batch_norm else head[0].bias)
        # Per-pixel standardisation of the depth image (identity unless set from the training
        # images, ``standardize_depth``); buffers, so checkpoints carry them.
        self.register_buffer("depth_mean", torch.zeros(1, 1, *DEPTH_SHAPE))
        self.register_buffer("depth_scale", torch.ones(1, 1, *DEPTH_SHAPE))

    def set_depth_statistics(self, images: torch.Tensor, floor: float = 0.02) -> None:
        """Standardise inputs by the per-pixel mean and std (>= ``floor``) of ``images``."""
        images = images.reshape(-1, 1, *DEPTH_SHAPE).float()
        self.depth_mean.copy_(images.mean(0, keepdim=True))
        self.depth_scale.copy_(images.std(0, keepdim=True).clamp_min(floor))

    def forward(self, depth: torch.Tensor) -> list[torch.Tensor]:
        depth = (depth - self.depth_mean) / self.depth_scale
        h = self.conv(depth).flatten(1)  # (K, 1120)
        h = self.fc_obs0(h)  # (K, obs_width)
        return [head(h) for head in self.heads]


class ConditionedMLP(nn.Module):
    """The FC trunk shared by G, E and D, gated by its own :class:`ConditionFeatures`."""

    def __init__(self, params: ModelParams, out_dim: int):
        super().__init__()
        self.params = params
        widths = (6, *params.trunk)
        layers = []
        for n in range(len(params.trunk)):
            lin = nn.Linear(widths[n], widths[n + 1])
            # paper: SN on the hidden layers 2..7, not on the first and the output layer
            if params.spectral_norm and n > 0:
                lin = spectral_norm(lin)
            layers.append(lin)
        self.layers = nn.ModuleList(layers)
        self.out = nn.Linear(widths[-1], out_dim)
        self.act = nn.LeakyReLU(params.negative_slope)
        self.gate_layers = tuple(g - 1 for g in params.gated)  # 0-based
        self.features = ConditionFeatures(params, tuple(params.trunk[g] for g in self.gate_layers))

    def condition_features(self, depth: torch.Tensor) -> list[torch.Tensor]:
        """The three gates (K, w) of condition images (K, 1, 60, 80) (or (K, 60, 80))."""
        if depth.dim() == 3:
            depth = depth.unsqueeze(1)
        return self.features(depth)

    def forward_features(
        self, x: torch.Tensor, gates: list[torch.Tensor], index: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Trunk output for inputs x (B, 6) under precomputed gates (K, w) broadcast by index."""
        k, b = gates[0].shape[0], x.shape[0]
        if index is None:
            if k not in (1, b):
                raise ValueError(f"{k} condition images for {b} samples: pass an index (B,)")
            index = torch.zeros(b, dtype=torch.long, device=x.device) if k == 1 else None
        h = x
        g = 0
        for n, layer in enumerate(self.layers):
            h = self.act(layer(h))
            if n in self.gate_layers:
                gate = gates[g]
                h = h * (gate if index is None else gate[index])  # (B, w)
                g += 1
        return self.out(h)

    def forward(
        self, x: torch.Tensor, depth: torch.Tensor, index: torch.Tensor | None = None
    ) -> torch.Tensor:
        return self.forward_features(x, self.condition_features(depth), index)


class Generator(ConditionedMLP):
    """G(z, c): latent z (B, 6) in [0, 1] -> scaled posture (B, 6)."""

    def __init__(self, params: ModelParams):
        super().__init__(params, 6)

    def forward_features(self, x, gates, index=None):
        r = super().forward_features(x, gates, index)
        return x + r if self.params.residual else r


class Encoder(ConditionedMLP):
    """E(theta, c): scaled posture (B, 6) -> latent z (B, 6); G and E share the structure."""

    def __init__(self, params: ModelParams):
        super().__init__(params, 6)

    def forward_features(self, x, gates, index=None):
        r = super().forward_features(x, gates, index)
        m = self.params.encoder_margin
        if m is not None:
            # squashed into [m, 1 - m]; with residual, around the identity: logit(x) + r
            base = torch.logit(x.clamp(1e-3, 1 - 1e-3)) if self.params.residual else 0.0
            return m + (1 - 2 * m) * torch.sigmoid(base + r)
        return x + r if self.params.residual else r


class FlowGenerator(nn.Module):
    """Extension (``model.kind: flow``, issue 11): G(z, c) = T_c(z), a conditional neural spline
    flow (zuko's coupling NSF) that maps the latent cube [0, 1]^6 one-to-one onto the scaled
    joint cube. Each coupling moves one half of the coordinates by monotonic rational-quadratic
    splines of [-B, B] onto itself, so the cube maps onto the cube; the splines' hyper networks
    see the other half and the condition features (one FC_obs head of width ``flow_context``
    on the same condition branch as the trunks). The last layer of every hyper network starts
    at zero: G starts as the identity, like the residual trunk."""

    #: spline (co)domain of zuko's MonotonicRQSTransform; the cube [0, 1] is mapped onto it
    BOUND = 5.0
    #: forward_features treats its samples independently (no batch norm after the condition
    #: branch), so one call on concatenated inputs equals separate calls (train._evaluate)
    independent_samples = True

    def __init__(self, params: ModelParams):
        super().__init__()
        import zuko

        self.params = params
        self.features = ConditionFeatures(params, (params.flow_context,))
        flow = zuko.flows.NSF(
            6,
            context=params.flow_context,
            bins=params.flow_bins,
            transforms=params.flow_transforms,
            passes=2,
            hidden_features=tuple(params.flow_hidden),
        )
        self.transform = flow.transform  # lazy: context (B, w) -> the composed bijection
        for t in self.transform.transforms:
            last = [m for m in t.hyper.modules() if isinstance(m, nn.Linear)][-1]
            nn.init.zeros_(last.weight)
            nn.init.zeros_(last.bias)

    def condition_features(self, depth: torch.Tensor) -> list[torch.Tensor]:
        """The flow's context (K, flow_context) of condition images, as a one-element list."""
        if depth.dim() == 3:
            depth = depth.unsqueeze(1)
        return self.features(depth)

    def _bijection(self, n: int, gates: list[torch.Tensor], index: torch.Tensor | None):
        ctx = gates[0]
        if index is not None:
            ctx = ctx[index]
        elif ctx.shape[0] != n:
            if ctx.shape[0] != 1:
                raise ValueError(f"{ctx.shape[0]} condition images for {n} samples: pass an index")
            ctx = ctx.expand(n, -1)
        return self.transform(ctx)

    def forward_features(self, z, gates, index=None):
        u = self.BOUND * (2.0 * z - 1.0)
        return 0.5 * (self._bijection(len(z), gates, index)(u) / self.BOUND + 1.0)

    def inverse_features(self, x, gates, index=None):
        """T_c^-1(x): the exact inverse (two coupling passes, analytic spline inverses)."""
        u = self.BOUND * (2.0 * x - 1.0)
        return 0.5 * (self._bijection(len(x), gates, index).inv(u) / self.BOUND + 1.0)

    def forward(self, z, depth, index=None):
        return self.forward_features(z, self.condition_features(depth), index)


class FlowEncoder(nn.Module):
    """Extension (``model.kind: flow``): E = G^-1 exactly, with G's weights. It holds the
    generator without registering it, so E has no parameters or state of its own (the
    optimiser, the checkpoint and ``.to`` see the weights once, through G)."""

    independent_samples = True  # (see FlowGenerator)

    def __init__(self, generator: FlowGenerator):
        super().__init__()
        object.__setattr__(self, "_generator", generator)

    @property
    def features(self) -> ConditionFeatures:
        return self._generator.features

    @property
    def params(self) -> ModelParams:
        return self._generator.params

    def condition_features(self, depth: torch.Tensor) -> list[torch.Tensor]:
        return self._generator.condition_features(depth)

    def forward_features(self, x, gates, index=None):
        return self._generator.inverse_features(x, gates, index)

    def forward(self, x, depth, index=None):
        return self.forward_features(x, self.condition_features(depth), index)


class Discriminator(ConditionedMLP):
    """D(theta, c): scaled posture (B, 6) -> logit (B, 1) of "a collision-free data posture"."""

    def __init__(self, params: ModelParams):
        super().__init__(params, 1)


@dataclass
class LatentModel:
    """A trained (or fresh) cGAN with numpy helpers in radians; networks kept in eval mode."""

    generator: Generator | FlowGenerator
    encoder: Encoder | FlowEncoder
    discriminator: Discriminator
    params: ModelParams
    train_params: dict = field(default_factory=dict)
    step: int = 0
    variant: str = ""

    def __post_init__(self) -> None:
        for net in (self.generator, self.encoder, self.discriminator):
            net.eval()

    @property
    def device(self) -> torch.device:
        """Where the networks live (the helpers follow it; results come back as numpy)."""
        return next(self.generator.parameters()).device

    def _depth(self, depth) -> torch.Tensor:
        arr = np.asarray(depth, dtype=np.float32)
        if arr.shape != DEPTH_SHAPE:
            raise InputError(f"depth image: expected shape {DEPTH_SHAPE}, got {arr.shape}")
        return torch.from_numpy(arr)[None, None].to(self.device)  # (1, 1, 60, 80)

    def _tensor(self, arr: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(arr, dtype=torch.float32, device=self.device)

    @staticmethod
    def _rows(x, what: str) -> np.ndarray:
        arr = np.asarray(x, dtype=float)
        arr = arr[None] if arr.ndim == 1 else arr
        if arr.ndim != 2 or arr.shape[1] != 6:
            raise InputError(f"{what}: expected shape (N, 6), got {np.asarray(x).shape}")
        return arr

    @torch.no_grad()
    def encode(self, theta, depth) -> np.ndarray:
        """z = E(theta, c): postures (N, 6) radians -> latent codes (N, 6) (float64)."""
        x = self._tensor(scale_joints(self._rows(theta, "theta")))
        return self.encoder(x, self._depth(depth)).double().cpu().numpy()

    @torch.no_grad()
    def generate(self, z, depth) -> np.ndarray:
        """theta = G(z, c): latent codes (N, 6), clamped to [0, 1] -> postures (N, 6) radians.

        G's scaled output is clamped to [0, 1] too, so every posture is inside the joint ranges.
        """
        zt = self._tensor(self._rows(z, "z")).clamp(0.0, 1.0)
        out = self.generator(zt, self._depth(depth)).clamp(0.0, 1.0)
        return unscale_joints(out.double().cpu().numpy())

    @torch.no_grad()
    def discriminator_logit(self, theta, depth) -> np.ndarray:
        """D's logit (N,) for postures (N, 6) radians (high = looks like a free data posture)."""
        x = self._tensor(scale_joints(self._rows(theta, "theta")))
        return self.discriminator(x, self._depth(depth))[:, 0].double().cpu().numpy()


def build_networks(
    params: ModelParams, seed: int = 0
) -> tuple[nn.Module, nn.Module, Discriminator]:
    """Fresh G, E, D with weights drawn from ``seed`` (independent of the global RNG state);
    for ``kind: flow`` E is G's inverse (:class:`FlowEncoder`)."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        if params.kind == "flow":
            g = FlowGenerator(params)
            return g, FlowEncoder(g), Discriminator(params)
        return Generator(params), Encoder(params), Discriminator(params)


def build_model(params: ModelParams | None = None, seed: int = 0) -> LatentModel:
    """An untrained :class:`LatentModel` (tiny sizes when ``params`` is None; for tests)."""
    if params is None:
        params = ModelParams(
            trunk=(16, 16, 16, 16, 16, 16, 16), conv_channels=(2, 2, 2, 2, 2), obs_width=16
        )
    g, e, d = build_networks(params, seed)
    return LatentModel(g, e, d, params)


def save_model(
    path: str | Path,
    model: LatentModel,
    extra: dict | None = None,
) -> None:
    """Write the self-describing checkpoint: weights, model args, resolved params, step (and
    whatever ``extra`` holds, e.g. optimiser and RNG state), atomically."""
    from latentcgan.files import write_bytes

    payload = {
        "format": CHECKPOINT_FORMAT,
        "model_args": to_dict(model.params),
        "train_params": dict(model.train_params),
        "variant": model.variant,
        "step": int(model.step),
        "generator": model.generator.state_dict(),
        "encoder": model.encoder.state_dict(),
        "discriminator": model.discriminator.state_dict(),
        **(extra or {}),
    }
    buf = io.BytesIO()
    torch.save(payload, buf)
    write_bytes(path, buf.getvalue())


def read_checkpoint(path: str | Path) -> dict:
    """The raw checkpoint dict, or :class:`InputError` naming the file and what was expected."""
    path = Path(path)
    if not path.is_file():
        raise InputError(
            f"{path}: no such model checkpoint (expected models/<variant>/model.pt "
            "written by the train stage; run `dvc repro train`)"
        )
    try:
        payload = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # torch raises many kinds for a truncated/corrupt file
        raise InputError(
            f"{path}: not a readable torch checkpoint ({type(exc).__name__})"
        ) from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        got = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise InputError(f"{path}: expected a {CHECKPOINT_FORMAT} checkpoint, got {got!r}")
    return payload


def model_from_checkpoint(payload: dict, path: str | Path = "checkpoint") -> LatentModel:
    """Rebuild a :class:`LatentModel` from a checkpoint dict (see :func:`read_checkpoint`)."""
    try:
        params = from_mapping(ModelParams, "model", payload["model_args"])
        g, e, d = build_networks(params)
        for net, key in ((g, "generator"), (e, "encoder"), (d, "discriminator")):
            state = dict(payload[key])
            # checkpoints from before depth standardisation existed: identity standardisation
            own = net.state_dict()
            for buf in ("features.depth_mean", "features.depth_scale"):
                if buf in own:  # (a flow's E has no state of its own)
                    state.setdefault(buf, own[buf])
            net.load_state_dict(state)
    except (KeyError, RuntimeError) as exc:
        raise InputError(f"{path}: checkpoint does not match its model args ({exc})") from None
    return LatentModel(
        g,
        e,
        d,
        params,
        train_params=payload.get("train_params", {}),
        step=int(payload.get("step", 0)),
        variant=payload.get("variant", ""),
    )


def load_model(path: str | Path) -> LatentModel:
    """Load ``models/<variant>/model.pt`` as a :class:`LatentModel` (eval mode, CPU)."""
    return model_from_checkpoint(read_checkpoint(path), path)
