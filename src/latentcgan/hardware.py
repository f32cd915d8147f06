"""Where torch runs and what it runs on: the one device resolver and the machine line of every
timing report. Cross-cutting (beside ``config``, ``files``, ``errors``): imports only those."""

from __future__ import annotations

import os
import platform

import torch

from latentcgan.errors import InputError


def resolve_device(name: str, key: str) -> torch.device:
    """``auto`` -> cuda when available, else cpu; ``cuda`` without a GPU is an InputError that
    names the params ``key`` (e.g. ``train.device``)."""
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise InputError(f"params key {key}: cuda asked for but torch sees no GPU")
    return torch.device(name)


def machine_description(threads: int) -> str:
    """One line naming the CPU, its cores and torch's thread count (for every timing report)."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} logical cores (shared), torch {torch.__version__} with "
        f"{threads} intra-op thread(s), Python {platform.python_version()}"
    )
