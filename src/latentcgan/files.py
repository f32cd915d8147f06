"""Atomic, deterministic file output: temp file in the same folder, then rename.

Every writer in the project goes through here, so a failed or interrupted run never leaves a
partial output behind and the same inputs give the same bytes.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from latentcgan.errors import InputError

_ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # fixed: np.savez stamps the wall clock into the archive


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it over ``path`` only on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    os.chmod(tmp, 0o644)  # mkstemp makes 0600 files; outputs are meant to be shared
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | os.PathLike, text: str) -> None:
    write_bytes(path, text.encode())


def write_json(path: str | os.PathLike, obj) -> None:
    """Pretty, key-sorted JSON with a trailing newline (stable diffs in git)."""
    write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def save_npz(path: str | os.PathLike, **arrays: np.ndarray) -> None:
    """Like ``np.savez_compressed`` but byte-for-byte reproducible (fixed zip dates)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, member.getvalue())
    write_bytes(path, buf.getvalue())


def load_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Load every array of an ``.npz`` or raise :class:`InputError` naming the file."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise InputError(f"{path}: not a readable .npz archive ({exc})") from None


#: Where the wall-clock half of a stage's metrics goes (see :func:`write_metrics`).
TIMINGS_DIR = Path("metrics/timings")


def split_wall_clock(metrics: dict, wall_clock: list[str]) -> tuple[dict, dict]:
    """Split ``metrics`` into (deterministic, wall-clock) dicts. ``wall_clock`` lists key paths
    such as ``"seconds"`` or ``"rows.*.seconds"`` (``.`` between levels, ``*`` = every key at
    that level; keys may contain ``/``); the wall-clock dict keeps the same nesting.
    ``metrics`` itself is not changed."""

    def take(src: dict, parts: list[str], out: dict) -> None:
        keys = list(src) if parts[0] == "*" else [parts[0]]
        for key in keys:
            if key not in src:
                continue
            if len(parts) == 1:
                out[key] = src.pop(key)
            elif isinstance(src[key], dict):
                take(src[key], parts[1:], out.setdefault(key, {}))
                if not out[key]:
                    del out[key]

    rest = json.loads(json.dumps(metrics, default=_json_default))
    timings: dict = {}
    for path in wall_clock:
        take(rest, path.split("."), timings)
    return rest, timings


def write_metrics(path: str | os.PathLike, metrics: dict, wall_clock: list[str]) -> None:
    """Write ``metrics`` to ``path`` without its wall-clock keys, and those keys (same nesting)
    to ``metrics/timings/<path relative to metrics/>``, so that rerunning a stage on the same
    inputs changes only the timings file."""
    rest, timings = split_wall_clock(metrics, wall_clock)
    path = Path(path)
    write_json(path, rest)
    write_json(TIMINGS_DIR / path.relative_to("metrics"), timings)


def save_png(fig, path: str | os.PathLike, dpi: int = 110) -> Path:
    """Write a matplotlib figure as PNG atomically, without the matplotlib version in its
    metadata (so figures are byte-stable across patch releases), close it, return the path."""
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, metadata={"Software": None})
    plt.close(fig)
    return path
