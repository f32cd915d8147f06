"""Rerun recordings of planning episodes: one ``.rrd`` per episode, built from ``record_rerun``.

The robot, shelf, depth image and path logging are ``record_rerun``'s functions; this module
adds only what an evaluation episode has beyond a trajectory: the colliding postures (red
markers at their flange positions, labelled with the waypoint and the collision kinds, and a
per-waypoint ``path/colliding`` series with the shelf clearance; on the ``time`` timeline, a
red label with the collision kinds at the flange while the posture under the cursor
collides, ``world/colliding_now``) and a text panel with the query and the verdict. The robot
moves along the generated path on the ``time`` timeline at a nominal 10 ms per waypoint (the
path is not time-parameterised); every per-waypoint series is on that timeline too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from latentcgan.recording import rerun_recordings as rrec
from latentcgan.world.regions import world_region_boxes
from latentcgan.world.scene import Condition, Scene

SECONDS_PER_WAYPOINT = 0.01
COLLISIONS = "world/collisions"
COLLIDING_NOW = "world/colliding_now"
REGIONS = "world/regions"
VERDICT = "episode"


def waypoint_times(n: int) -> np.ndarray:
    """The nominal time (s) of each of ``n`` waypoints on the ``time`` timeline."""
    return np.arange(n) * SECONDS_PER_WAYPOINT


def _kinds(e, k: int) -> str:
    kinds = [
        name
        for name, flags in (
            ("self", e.self_collision),
            ("env", e.env_collision),
            ("shelf", e.shelf_collision),
        )
        if flags[k]
    ]
    return "+".join(kinds)


def episode_text(e, info: dict) -> str:
    """Markdown summary of one episode (query, depth image used, verdict)."""
    verdict = (
        "success"
        if e.success
        else ("collision-free, not reached" if e.collision_free else "collides")
    )
    lines = [
        f"# Episode: query {e.query} — {verdict}",
        "",
        f"- condition {info['condition']} (grid {info['condition_index']}, {info['split']}); "
        f"depth image of grid condition {e.depth_condition_index} ({info['mode']})",
        f"- {info['start_region']} → {info['goal_region']}",
        f"- reconstruction error start {100 * e.start_error:.1f} cm, "
        f"goal {100 * e.goal_error:.1f} cm",
        f"- colliding postures {int(e.colliding.sum())} of {len(e.colliding)}; "
        f"dense check: {e.dense_free}",
    ]
    return "\n".join(lines)


def log_collisions(rec, scene: Scene, e) -> None:
    """Red markers at the flange of colliding postures; the colliding flag and clearance series."""
    import rerun as rr

    bad = np.flatnonzero(e.colliding)
    if len(bad):
        flange = scene.flange_position(e.joint_path[bad])
        rec.log(
            COLLISIONS,
            rr.Points3D(
                flange,
                radii=0.015,
                colors=[[230, 30, 30]] * len(bad),
                labels=[f"{k}: {_kinds(e, k)}" for k in bad],
            ),
            static=True,
        )
    # the posture under the time cursor, when it collides: a red label with the collision kinds
    # at its flange (the point itself is hidden in the wrist; the label is what shows)
    time = waypoint_times(len(e.colliding))
    flange_all = scene.flange_position(e.joint_path)
    lengths = e.colliding.astype(np.int64)
    labels = [f"colliding: {_kinds(e, k)}" for k in bad]
    rr.send_columns(
        COLLIDING_NOW,
        indexes=[rr.TimeColumn(rrec.TIMELINE, duration=time)],
        columns=[
            *rr.Points3D.columns(positions=flange_all[bad]).partition(lengths),
            *rr.Points3D.columns(
                radii=np.full(len(bad), 0.03), colors=[[255, 40, 40]] * len(bad), labels=labels
            ).partition(lengths),
        ],
        recording=rec,
    )
    index = rrec.path_index(len(e.colliding), time)
    for name, values in (("colliding", e.colliding.astype(float)), ("clearance", e.clearance)):
        rr.send_columns(
            f"path/{name}",
            indexes=index,
            columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
            recording=rec,
        )


def log_regions(rec, scene: Scene, start_region: str, goal_region: str) -> None:
    """The four start/goal region boxes as wireframes; the episode's start green, goal blue."""
    import rerun as rr

    boxes = world_region_boxes(scene.condition)
    colors = {start_region: [40, 200, 40], goal_region: [40, 90, 230]}
    rec.log(
        REGIONS,
        rr.Boxes3D(
            mins=[lo for lo, _ in boxes.values()],
            sizes=[hi - lo for lo, hi in boxes.values()],
            labels=list(boxes),
            colors=[colors.get(name, [150, 150, 150]) for name in boxes],
            fill_mode="majorwireframe",
        ),
        static=True,
    )


def blueprint():
    """3D scene above the depth image given to G and E; the verdict, the joint path, the
    colliding flag and the shelf clearance stacked on the right, on the ``time`` timeline."""
    import rerun.blueprint as rrb

    view3d, _ = rrec._scene_views()
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                view3d,
                rrb.Spatial2DView(origin=rrec.CAMERA, name="condition given to G and E"),
                row_shares=[3, 1],
            ),
            rrb.Vertical(
                rrb.TextDocumentView(origin=VERDICT, name="episode"),
                rrb.Tabs(
                    rrb.TimeSeriesView(origin="path/joint", name="joint path (rad)"),
                    rrb.TimeSeriesView(origin="path/latent", name="latent path"),
                ),
                rrb.TimeSeriesView(
                    origin="path/colliding",
                    name="colliding (1) per waypoint",
                    plot_legend=rrb.PlotLegend(visible=False),
                ),
                rrb.TimeSeriesView(
                    origin="path/clearance",
                    name="shelf clearance (m)",
                    plot_legend=rrb.PlotLegend(visible=False),
                ),
                row_shares=[1, 2, 1, 1],
            ),
            column_shares=[3, 2],
        ),
        *rrec.panels(),
    )


def record_episode(path, scene: Scene, e, info: dict, depth: np.ndarray, recording_id: str) -> None:
    """Write one episode's ``.rrd``: moving robot, shelf, depth image given, paths, collisions."""
    import rerun as rr

    scene.set_condition(Condition(**info["condition"]))
    rec, memory = rrec.new_recording(recording_id)
    rrec.log_robot_meshes(rec, scene)
    rrec.log_shelf(rec, scene)
    rrec.log_depth_image(rec, depth)
    time = waypoint_times(len(e.joint_path))
    rrec.log_robot_motion(rec, scene, time, e.joint_path)
    rrec.log_joint_path(rec, scene, e.joint_path, time=time)
    rrec.log_latent_path(rec, e.latent_path, time=time)
    log_collisions(rec, scene, e)
    log_regions(rec, scene, info["start_region"], info["goal_region"])
    rec.log(
        VERDICT,
        rr.TextDocument(episode_text(e, info), media_type=rr.MediaType.MARKDOWN),
        static=True,
    )
    rrec.save(rec, memory, path, blueprint())


def record_episodes(
    folder, stage: str, scene: Scene, episodes: list, infos: list[dict], depth: np.ndarray
) -> list[Path]:
    """One ``<folder>/<stage>_query<q>.rrd`` per episode; ``depth[i]`` = image of grid index i."""
    paths = []
    for e, info in zip(episodes, infos, strict=True):
        path = Path(folder) / f"{stage}_query{e.query:04d}.rrd"
        record_episode(path, scene, e, info, depth[e.depth_condition_index], f"{stage}-q{e.query}")
        paths.append(path)
    return paths
