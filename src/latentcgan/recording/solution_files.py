"""The files of one solved query, written the same way by ``latentcgan plan`` and the export
stage: the MCAP trajectory file and, optionally, its Rerun recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from latentcgan.files import write_bytes
from latentcgan.recording.rerun_recordings import record_trajectory
from latentcgan.world.scene import Scene


def write_solution_files(
    mcap_path: Path,
    mcap_bytes: bytes,
    scene: Scene,
    solution,
    depth: np.ndarray,
    rrd_path: Path | None = None,
    recording_id: str = "",
) -> list[str]:
    """Write ``mcap_bytes`` (from ``trajectory_mcap.export_bytes``) to ``mcap_path`` and, when
    ``rrd_path`` is given, the recording of ``solution`` (a ``motion.solve.Solution``) under the
    fixed ``recording_id``; both atomically. Returns the paths written, MCAP first."""
    write_bytes(mcap_path, mcap_bytes)
    files = [str(mcap_path)]
    if rrd_path is not None:
        record_trajectory(
            rrd_path,
            scene,
            solution.trajectory,
            solution.joint_path,
            depth,
            recording_id=recording_id,
            latent_path=solution.latent_path,
        )
        files.append(str(rrd_path))
    return files
