"""Typed parameters: ``params.yaml`` is the one source; each section is a frozen dataclass.

Every stage loads only the sections it reads (the keys ``dvc.yaml`` lists for it). Unknown keys,
missing sections and wrong types fail before any heavy work with a message naming the key.
Profiles (``profiles/<name>.yaml``) are partial overlays merged into ``params.yaml`` by
``python -m latentcgan.config apply profiles/<name>.yaml`` (what ``make repro PROFILE=...`` runs).
"""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from dataclasses import dataclass, fields
from pathlib import Path

import yaml

from latentcgan.errors import InputError

PARAMS_FILE = "params.yaml"


@dataclass(frozen=True)
class SceneParams:
    """How the condition images are made."""

    depth_supersample: int = 3
    """Rays per pixel side for the 60 x 80 depth image (s x s rays averaged per pixel)."""


@dataclass(frozen=True)
class CollectParams:
    """The ``collect`` stage: random postures labelled for every training condition."""

    n_postures: int = 50_000
    """Uniform random postures in the joint ranges (paper: 50,000 data points)."""
    seed: int = 0
    """Seed of the posture sampler."""
    workers: int = 2
    """Worker processes (MuJoCo checks don't speed up with threads)."""
    shard_size: int = 10_000
    """Postures per compressed shard file."""
    chunk_size: int = 500
    """Postures per work item sent to a worker (progress-bar granularity)."""


def _check_type(section: str, name: str, value, annotation) -> object:
    """Coerce/validate one value against a (string) annotation; raise InputError on mismatch."""
    hint = annotation
    origin = typing.get_origin(hint)
    key = f"{section}.{name}"
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if hint in (int, float, str, bool):
        if isinstance(value, bool) and hint is not bool:
            raise InputError(f"params key {key}: expected {hint.__name__}, got {value!r}")
        if not isinstance(value, hint):
            raise InputError(f"params key {key}: expected {hint.__name__}, got {value!r}")
        return value
    if origin in (list, tuple):
        if not isinstance(value, list | tuple):
            raise InputError(f"params key {key}: expected a list, got {value!r}")
        (item,) = typing.get_args(hint)[:1]
        return tuple(_check_type(section, f"{name}[]", v, item) for v in value)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _check_type(section, name, value, arg)
            except InputError:
                pass
        raise InputError(f"params key {key}: {value!r} does not match {hint}")
    if origin is dict or hint is dict:
        if not isinstance(value, dict):
            raise InputError(f"params key {key}: expected a mapping, got {value!r}")
        return value
    return value


def from_mapping(cls, section: str, raw: dict):
    """Build dataclass ``cls`` from ``raw``, rejecting unknown keys and wrong types."""
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise InputError(f"params section {section!r}: expected a mapping, got {raw!r}")
    known = {f.name: f for f in fields(cls)}
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(raw) - set(known))
    if unknown:
        raise InputError(
            f"params section {section!r}: unknown key(s) {', '.join(unknown)}; "
            f"known keys are {', '.join(known)}"
        )
    values = {n: _check_type(section, n, v, hints[n]) for n, v in raw.items()}
    obj = cls(**values)
    validate = getattr(obj, "validate", None)
    if validate is not None:
        validate()
    return obj


def load_raw(path: str | Path = PARAMS_FILE) -> dict:
    """Parse ``params.yaml`` (or another file) into a dict, with a clear error when unreadable."""
    try:
        with open(path) as f:
            raw = yaml.safe_load(f) or {}
    except FileNotFoundError:
        raise InputError(f"{path}: no such params file") from None
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(raw, dict):
        raise InputError(f"{path}: expected a mapping of sections at the top level")
    return raw


def load_section(section: str, cls, path: str | Path = PARAMS_FILE):
    """Load one section of ``params.yaml`` as dataclass ``cls``."""
    raw = load_raw(path)
    if section not in raw:
        raise InputError(f"{path}: missing section {section!r}")
    return from_mapping(cls, section, raw[section])


def to_dict(obj) -> dict:
    """A params dataclass as a plain dict (tuples as lists), e.g. to store in a checkpoint."""

    def plain(v):
        if isinstance(v, tuple):
            return [plain(x) for x in v]
        return v

    return {k: plain(v) for k, v in dataclasses.asdict(obj).items()}


def merge(base: dict, overlay: dict, where: str = "") -> dict:
    """Deep-merge ``overlay`` into ``base``; an overlay key absent from ``base`` is an error."""
    out = dict(base)
    for key, value in overlay.items():
        name = f"{where}{key}"
        if key not in base:
            raise InputError(f"profile key {name}: not a key of params.yaml")
        if isinstance(value, dict) and isinstance(base[key], dict):
            out[key] = merge(base[key], value, f"{name}.")
        else:
            out[key] = value
    return out


def apply_profile(profile: str | Path, params: str | Path = PARAMS_FILE) -> None:
    """Merge a profile overlay into ``params.yaml`` (atomically)."""
    from latentcgan.files import write_text

    merged = merge(load_raw(params), load_raw(profile))
    write_text(params, yaml.safe_dump(merged, sort_keys=False))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m latentcgan.config",
        description="Apply a profile overlay (profiles/<name>.yaml) to params.yaml.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("apply", help="merge PROFILE into params.yaml")
    p.add_argument("profile", help="path of the overlay, e.g. profiles/tiny.yaml")
    p.add_argument("--params", default=PARAMS_FILE)
    args = parser.parse_args(argv)
    try:
        apply_profile(args.profile, args.params)
    except InputError as exc:
        raise SystemExit(f"error: {exc}") from None


if __name__ == "__main__":
    main()
