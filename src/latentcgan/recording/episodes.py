"""One reusable MCAP episode logger: every stage that plans episodes logs them the same way.

A log is one MCAP file under ``logs/episodes/`` (``<stage>[_<variant>].mcap``). Each record
type is a channel with a JSON-schema schema (``encoding = "jsonschema"``) and JSON messages, so
the ``mcap`` Python reader, the ``mcap`` CLI and Foxglove read it without project code. A message's
log and publish time is the episode number in seconds (``episode * 1e9`` ns): no wall clock, so
the same episodes give the same bytes, and Foxglove steps through episodes on its timeline.
Run-level facts (stage, variant, params) go into MCAP metadata records.

Usage::

    types = [RecordType("/episode/result", "latentcgan.EpisodeResult", {...json schema...})]
    with EpisodeLogger(episode_log_path("evaluate", "full"), types, {"run": {...}}) as log:
        log.log("/episode/result", episode=0, record={"success": True})

The file appears (atomically) only when the ``with`` block ends without an exception.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from latentcgan import __version__
from latentcgan.errors import InputError
from latentcgan.files import atomic_path

EPISODES_DIR = Path("logs/episodes")
NS_PER_EPISODE = 1_000_000_000
DECIMALS = 6  # floats are rounded to 1e-6 (rad, m) in the JSON messages


@dataclass(frozen=True)
class RecordType:
    """A channel of the log: its topic, schema name and JSON schema (a dict)."""

    topic: str
    name: str
    schema: dict


def episode_log_path(stage: str, variant: str | None = None, root: str | Path = EPISODES_DIR):
    """``logs/episodes/<stage>[_<variant>].mcap``."""
    return Path(root) / (f"{stage}_{variant}.mcap" if variant else f"{stage}.mcap")


def array_schema(item: dict, description: str = "") -> dict:
    """JSON schema of a list (e.g. a path: a list of 6-vectors)."""
    out = {"type": "array", "items": item}
    if description:
        out["description"] = description
    return out


VECTOR = {"type": "array", "items": {"type": "number"}}
#: JSON schema of a path (T, 6) of postures or codes.
PATH = {"type": "array", "items": VECTOR}


def to_jsonable(value):
    """numpy arrays/scalars -> lists/Python numbers with floats rounded to ``DECIMALS``."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "f":
            return np.round(value, DECIMALS).tolist()
        return value.tolist()
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return round(value, DECIMALS) if np.isfinite(value) else None
    return value


class EpisodeLogger:
    """Writes records of declared types to one MCAP file (see the module docstring)."""

    def __init__(
        self,
        path: str | Path,
        record_types: Sequence[RecordType],
        metadata: dict[str, dict] | None = None,
    ):
        self.path = Path(path)
        self._stack = contextlib.ExitStack()
        tmp = self._stack.enter_context(atomic_path(self.path))
        self._file = self._stack.enter_context(open(tmp, "wb"))
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"latentcgan {__version__}")
        self._channels: dict[str, int] = {}
        for rt in record_types:
            schema = {"title": rt.name, "type": "object", **rt.schema}
            sid = self._writer.register_schema(
                name=rt.name, encoding="jsonschema", data=_dumps(schema)
            )
            self._channels[rt.topic] = self._writer.register_channel(
                topic=rt.topic, message_encoding="json", schema_id=sid
            )
        for name, data in (metadata or {}).items():
            self._writer.add_metadata(
                name, {str(k): _metadata_value(v) for k, v in sorted(data.items())}
            )

    def log(self, topic: str, episode: int, record: dict) -> None:
        """Write one record of episode ``episode`` (its number sets the message time)."""
        if topic not in self._channels:
            raise InputError(f"episode log: topic {topic!r} was not declared")
        t = int(episode) * NS_PER_EPISODE
        self._writer.add_message(
            self._channels[topic],
            log_time=t,
            publish_time=t,
            data=_dumps({"episode": int(episode), **record}),
            sequence=int(episode),
        )

    def close(self) -> None:
        self._writer.finish()
        self._stack.close()

    def __enter__(self) -> EpisodeLogger:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:  # discard the partial file
            self._stack.__exit__(exc_type, exc, tb)


def _dumps(obj) -> bytes:
    return json.dumps(to_jsonable(obj), sort_keys=True, separators=(",", ":")).encode()


def _metadata_value(v) -> str:
    return v if isinstance(v, str) else json.dumps(to_jsonable(v), sort_keys=True)


def read_episode_log(path: str | Path) -> tuple[dict[str, list[dict]], dict[str, dict[str, str]]]:
    """Topic -> decoded records (in log order), and metadata name -> mapping, of one log."""
    records: dict[str, list[dict]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            records.setdefault(channel.topic, []).append(json.loads(message.data))
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return records, metadata


def iter_episodes(path: str | Path) -> Iterator[dict[str, dict]]:
    """Episode by episode: {topic: record} for every episode number in the log."""
    records, _ = read_episode_log(path)
    by_episode: dict[int, dict[str, dict]] = {}
    for topic, items in records.items():
        for r in items:
            by_episode.setdefault(r["episode"], {})[topic] = r
    for k in sorted(by_episode):
        yield by_episode[k]
