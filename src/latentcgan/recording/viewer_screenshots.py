"""Screenshots of Rerun recordings as the Rerun viewer shows them, taken headless.

``make screenshots`` runs this module. The viewer of the pinned rerun-sdk runs without a window
(``ViewerClient.spawn(headless=True)``: an off-screen harness that renders with wgpu, here on
Mesa's Vulkan software rasteriser, Debian's ``mesa-vulkan-drivers``); the SDK opens a recording
in it, pauses the time cursor part-way through the ``time`` timeline and asks the viewer for a
screenshot of the whole window. Before it is opened, each recording is merged (``rerun rrd
merge``) with the blueprint that this checkout's code writes, so that recordings written before
a blueprint change are shown as new ones would be.

Outputs (PNG, committed, not DVC outputs): ``reports/figures/rerun_export.png`` (an exported
trajectory, ``logs/rerun/export/``), ``reports/figures/rerun_episode.png`` (an evaluated episode
with colliding postures, ``logs/rerun/evaluate_full/``) and ``reports/figures/rerun_mcap.png``
(an exported MCAP file as Rerun opens it, with the viewer's own layout).
"""

from __future__ import annotations

import argparse
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from latentcgan.errors import InputError
from latentcgan.files import write_bytes
from latentcgan.recording import episode_recordings, rerun_recordings

#: Where on the ``time`` timeline the cursor is put, as a fraction of the recording's span.
TIME_FRACTION = 0.5
#: The viewer is re-shot until two screenshots agree (meshes uploaded, plots laid out).
MAX_SHOTS = 8
SETTLE_S = 1.5


def entities(rrd: Path) -> set[str]:
    """Entity paths of a recording (``/world/robot/...``)."""
    import rerun as rr

    return {str(c.entity_path) for c in rr.chunk.RrdReader(str(rrd)).stream().to_chunks()}


def blueprint_for(rrd: Path):
    """The blueprint this checkout writes for the kind of recording ``rrd`` is."""
    names = entities(rrd)
    if f"/{episode_recordings.VERDICT}" in names:
        return episode_recordings.blueprint()
    if any(n.startswith("/plots/") for n in names):
        return rerun_recordings.trajectory_blueprint(
            any(n.startswith("/path/latent") for n in names)
        )
    return rerun_recordings.scene_blueprint()


def has_collisions(rrd: Path) -> bool:
    """Whether an episode recording marks colliding postures."""
    return f"/{episode_recordings.COLLISIONS}" in entities(rrd)


def pick_episode(folder: Path) -> Path | None:
    """The first episode recording under ``folder`` (sorted by name) with colliding postures."""
    return next((p for p in sorted(Path(folder).glob("*.rrd")) if has_collisions(p)), None)


def with_current_blueprint(rrd: Path, folder: Path) -> Path:
    """A copy of ``rrd`` with this checkout's blueprint merged in (it replaces the old one)."""
    rbl = folder / "current.rbl"
    blueprint_for(rrd).save(rerun_recordings.APPLICATION_ID, str(rbl))
    merged = folder / rrd.name
    rerun = Path(sys.executable).with_name("rerun")
    done = subprocess.run(
        [str(rerun if rerun.exists() else "rerun"), "rrd", "merge", str(rrd), str(rbl)],
        capture_output=True,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(f"rerun rrd merge {rrd}: {done.stderr.decode()[-400:]}")
    merged.write_bytes(done.stdout)
    return merged


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _set_time(viewer, timeline, fraction: float) -> float:
    """Pause the cursor at ``fraction`` of ``timeline``'s span; return that time in seconds."""
    at = int(timeline.start + fraction * (timeline.end - timeline.start))
    if timeline.time_type == "sequence":
        viewer.set_time(timeline.name, sequence=at, play_state="paused")
    elif timeline.time_type == "timestamp":
        viewer.set_time(timeline.name, timestamp=at * 1e-9, play_state="paused")
    else:
        viewer.set_time(timeline.name, duration=at * 1e-9, play_state="paused")
    return (at - timeline.start) * 1e-9


def screenshot(
    path: Path,
    png: Path,
    time_fraction: float = TIME_FRACTION,
    timeline: str | None = rerun_recordings.TIMELINE,
    current_blueprint: bool = True,
) -> dict:
    """Open ``path`` (``.rrd``, or any file the viewer reads, e.g. ``.mcap``) in a headless
    viewer, pause at ``time_fraction`` of ``timeline`` (None: the one the viewer picks), and
    write the viewer's screenshot to ``png``. ``current_blueprint`` merges this checkout's
    blueprint into an ``.rrd`` first. Returns what was shown (time, views and their reports)."""
    from rerun.experimental import ViewerClient

    path = Path(path)
    if not path.is_file():
        raise InputError(f"recording {path}: no such file")
    with tempfile.TemporaryDirectory() as tmp:
        shown_file = with_current_blueprint(path, Path(tmp)) if current_blueprint else path
        viewer = ViewerClient.spawn(headless=True, port=_free_port(), hide_welcome_screen=True)
        try:
            viewer.open(str(shown_file.resolve()))
            for _ in range(60):  # `open` answers before a large file is fully loaded
                state = viewer.get_state()
                if not state.loading and state.recordings:
                    break
                time.sleep(0.5)
            recording = state.recordings[0]
            name = timeline or recording.current_timeline
            line = next((t for t in recording.timelines if t.name == name), None)
            shown = {"file": path.name, "timeline": name, "time_s": None}
            if line is not None and line.end is not None:
                shown["time_s"] = round(_set_time(viewer, line, time_fraction), 3)
                shown["span_s"] = round((line.end - line.start) * 1e-9, 3)
            image, previous = b"", None
            for _ in range(MAX_SHOTS):
                time.sleep(SETTLE_S)
                image = viewer.take_screenshot()
                if image == previous:
                    break
                previous = image
            state = viewer.get_state()
            shown["views"] = {v.name: [r.summary for r in v.reports] for v in state.views}
        finally:
            viewer.quit()
    if not image:
        raise RuntimeError(f"the viewer returned no screenshot of {path}")
    write_bytes(png, image)
    return shown


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--export", type=Path, default=Path("logs/rerun/export"))
    parser.add_argument("--episodes", type=Path, default=Path("logs/rerun/evaluate_full"))
    parser.add_argument("--mcap", type=Path, default=Path("exports"))
    parser.add_argument("--out", type=Path, default=Path("reports/figures"))
    args = parser.parse_args(argv)

    def first(where: Path, pattern: str) -> Path | None:
        if where.is_file():
            return where
        return next(iter(sorted(where.glob(pattern))), None) if where.is_dir() else None

    episode = args.episodes if args.episodes.is_file() else None
    if episode is None and args.episodes.is_dir():
        episode = pick_episode(args.episodes)
    jobs = [
        ("rerun_export.png", first(args.export, "*.rrd"), args.export, {}),
        ("rerun_episode.png", episode, args.episodes, {}),
        # the MCAP as Rerun opens it: its own timeline, the viewer's own layout
        ("rerun_mcap.png", first(args.mcap, "*.mcap"), args.mcap, {"timeline": None}),
    ]
    missing = [str(where) for _, found, where, _ in jobs if found is None]
    if missing:
        print(f"error: no recording to show under {', '.join(missing)}", file=sys.stderr)
        return 2
    if shutil.which("rerun") is None and not Path(sys.executable).with_name("rerun").exists():
        print("error: the rerun viewer (rerun-sdk) is not installed", file=sys.stderr)
        return 2
    for name, found, _, options in jobs:
        current = found.suffix == ".rrd"
        shown = screenshot(found, args.out / name, current_blueprint=current, **options)
        print(f"wrote {args.out / name}: {shown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
