"""Data-parallel training across the processes ``torchrun`` starts (DDP semantics).

One process (no ``WORLD_SIZE`` in the environment, or 1) gets :data:`SINGLE`: every helper below
is then the identity and nothing is communicated, so single-process training is byte-for-byte the
code path it always was. Under ``torchrun --nproc_per_node N`` (or ``--nnodes`` > 1 with a
rendezvous endpoint) :func:`init` joins the process group from torchrun's variables (``RANK``,
``WORLD_SIZE``, ``LOCAL_RANK``, ``MASTER_ADDR``/``PORT``): NCCL with one GPU per process
(``cuda:LOCAL_RANK``) when training on CUDA, gloo on the CPU.

How a step is split (the global batch and the result do not depend on N beyond float rounding):

- every rank draws the *whole* global batch from the same seeded generator (cheap: indexing), so
  the batch RNG stays identical on all ranks and a rank-0 checkpoint resumes all of them;
- :func:`shard_batch` keeps rank r's share of the per-sample rows (r, r + N, r + 2N, ...: the
  latent-line rows, which come first in a batch, are spread evenly too) and *all* K condition
  images; every loss is a mean over its rows, so averaging the ranks' gradients (all-reduce at
  each optimiser step, :func:`prepare`) gives the single-process gradient of the global batch;
- this is what ``torch.nn.parallel.DistributedDataParallel`` does, done at the optimiser step
  instead of in the wrapper's backward hooks, because ``train_step`` calls each network's
  ``condition_features`` / ``forward_features`` several times per backward (D on free, fake and
  colliding postures; G on z, E(theta) and theta), which the wrapper's reducer does not support.

BatchNorm and spectral norm stay consistent across ranks. BN sits only in the condition
branches, which every rank runs on the same K images with the same weights, so the batch
statistics and running statistics are the single-process ones on every rank (no SyncBatchNorm
needed: the statistics are already over the global set of images). Spectral norm's power
iteration (buffers ``_u``, ``_v``) is a deterministic function of the identical weights, run the
same number of times on every rank. As a guard against hardware non-determinism (as DDP's
``broadcast_buffers``), each optimiser step also copies rank 0's buffers of the networks it
updates to the other ranks; ``tests/learning/test_distributed.py`` checks that all ranks end
with identical parameters and buffers.

Only rank 0 writes (model, DVCLive, metrics, resume checkpoints); it also reads the resume
checkpoint and :meth:`Context.broadcast` sends it to the others, so no shared file system is
needed for resume.
"""

from __future__ import annotations

import atexit
import dataclasses
import os
from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch._utils import _flatten_dense_tensors, _unflatten_dense_tensors

from latentcgan.config import TrainParams
from latentcgan.errors import InputError

#: Batch fields with one row per sample (sharded), per latent-line point (sharded), or per
#: condition image (kept whole on every rank). A new ``Batch`` field must be listed here.
PER_SAMPLE = ("index", "x_free", "clearance_free", "x_col", "shelf_col", "z")
PER_LINE = ("line_a", "line_b", "line_t")
SHARED = ("depth", "cond")
#: Batch fields of the issue-11 extensions: None unless they are on, which check_params refuses
#: under torchrun (their replay buffer and target draws are not split over ranks yet).
EXTENSION = (
    "path_start",
    "path_goal",
    "path_target",
    "path_index",
    "path_t",
    "path_weight",
    "smooth_t",
)


@dataclass(frozen=True)
class Context:
    """Where this process stands: rank, world size, its torch device."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: str = "cpu"

    @property
    def is_main(self) -> bool:
        """Rank 0: the only process that writes files."""
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1

    def broadcast(self, obj):
        """Rank 0's ``obj`` on every rank (a picklable object, e.g. a CPU state dict)."""
        if not self.distributed:
            return obj
        box = [obj]
        dist.broadcast_object_list(box, src=0)
        return box[0]

    def mean(self, values: dict[str, float]) -> dict[str, float]:
        """Per-key mean over the ranks (the logged loss of the global batch)."""
        if not self.distributed:
            return values
        keys = sorted(values)
        every = [None] * self.world_size
        dist.all_gather_object(every, keys)
        if any(k != keys for k in every):
            raise RuntimeError(f"rank {self.rank}: ranks log different metrics: {every}")
        t = torch.tensor([values[k] for k in keys], dtype=torch.float64, device=self.device)
        dist.all_reduce(t)
        return {k: float(v) / self.world_size for k, v in zip(keys, t.tolist(), strict=True)}


SINGLE = Context()


def is_main_process() -> bool:
    """Rank 0, or no torchrun (from the environment; usable before and after :func:`init`)."""
    return int(os.environ.get("RANK", "0")) == 0


def init(device: str) -> Context:
    """Join torchrun's process group (once per process) and pick this rank's device.

    ``device`` is the resolved ``train.device`` (``cpu`` or ``cuda``). Without torchrun (or with
    one process) nothing happens and :data:`SINGLE` (on ``device``) comes back.
    """
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return dataclasses.replace(SINGLE, device=device)
    rank = int(os.environ["RANK"])
    local = int(os.environ.get("LOCAL_RANK", "0"))
    cuda = str(device).startswith("cuda")
    if cuda:
        if local >= torch.cuda.device_count():
            raise InputError(
                f"LOCAL_RANK {local}: only {torch.cuda.device_count()} CUDA devices on this "
                "node (expected --nproc_per_node <= GPUs per node)"
            )
        torch.cuda.set_device(local)
        device = f"cuda:{local}"
    if not dist.is_initialized():
        dist.init_process_group("nccl" if cuda else "gloo")
        atexit.register(dist.destroy_process_group)
    return Context(rank=rank, world_size=world, local_rank=local, device=device)


def check_params(params: TrainParams, ctx: Context) -> None:
    """The global batch must split evenly: every rank gets as many samples and line points."""
    if not ctx.distributed:
        return
    n = ctx.world_size
    for key in ("hardneg_every", "lambda_path"):
        if getattr(params, key) > 0:
            raise InputError(
                f"params key train.{key}: the issue-11 extensions run in one process only "
                f"(got {getattr(params, key)} under torchrun with {n} processes)"
            )
    n_line = round(params.batch_size * params.line_fraction)
    if params.batch_size % n:
        raise InputError(
            f"params key train.batch_size: {params.batch_size} does not split over {n} "
            f"processes (expected a multiple of {n})"
        )
    if n_line % n:
        raise InputError(
            f"train.batch_size x train.line_fraction: {n_line} latent-line points do not split "
            f"over {n} processes (expected a multiple of {n})"
        )


def shard_batch(batch, ctx: Context):
    """This rank's share of a global batch (the batch itself in one process)."""
    if not ctx.distributed:
        return batch
    fields = {f.name for f in dataclasses.fields(batch)}
    unknown = fields - set(PER_SAMPLE) - set(PER_LINE) - set(SHARED) - set(EXTENSION)
    if unknown:
        raise RuntimeError(
            f"distributed.shard_batch: Batch fields {sorted(unknown)} are not listed in "
            "PER_SAMPLE, PER_LINE or SHARED"
        )
    out = {}
    for name in fields:
        value = getattr(batch, name)
        shared = name in SHARED or value is None
        out[name] = value if shared else value[ctx.rank :: ctx.world_size]
    return type(batch)(**out)


def _average_and_sync(params: list[torch.nn.Parameter], buffers: list[torch.Tensor], n: int):
    def hook(optimizer, args, kwargs):
        grads = [p.grad for p in params if p.grad is not None]
        if grads:
            flat = _flatten_dense_tensors(grads)
            dist.all_reduce(flat)
            flat.div_(n)
            for g, avg in zip(grads, _unflatten_dense_tensors(flat, grads), strict=True):
                g.copy_(avg)
        if buffers:
            flat = _flatten_dense_tensors(buffers)
            dist.broadcast(flat, src=0)
            for b, src in zip(buffers, _unflatten_dense_tensors(flat, buffers), strict=True):
                b.copy_(src)

    return hook


def prepare(modules: dict[str, torch.nn.Module], optimisers, ctx: Context) -> None:
    """Make the replicas one model: rank 0's parameters and buffers on every rank (as DDP's
    constructor does), and, before every ``optimiser.step()``, gradients averaged over the ranks
    and rank 0's buffers of the networks that optimiser updates. No-op in one process."""
    if not ctx.distributed:
        return
    with torch.no_grad():
        for mod in modules.values():
            every = [t.data for t in (*mod.parameters(), *mod.buffers())]
            for dtype in sorted({t.dtype for t in every}, key=str):  # one message per dtype
                tensors = [t for t in every if t.dtype == dtype]
                flat = _flatten_dense_tensors(tensors)
                dist.broadcast(flat, src=0)
                for t, src in zip(tensors, _unflatten_dense_tensors(flat, tensors), strict=True):
                    t.copy_(src)
    for opt in optimisers:
        params = [p for group in opt.param_groups for p in group["params"]]
        ids = {id(p) for p in params}
        buffers = [
            b
            for mod in modules.values()
            if any(id(p) in ids for p in mod.parameters())
            for b in mod.buffers()
            if b.is_floating_point()
        ]
        opt.register_step_pre_hook(_average_and_sync(params, buffers, ctx.world_size))
