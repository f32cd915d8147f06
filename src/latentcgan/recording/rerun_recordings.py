"""Rerun recordings (SPEC §5): the robot's meshes, the shelf, the depth image, paths and plots.

Only this module logs to Rerun. Each ``log_*`` function adds one thing to a recording stream;
:func:`record_trajectory` (``latentcgan plan``, the ``export`` stage) and :func:`record_scene`
(``latentcgan show``) compose them and write one ``.rrd`` atomically.

Reproducibility: a fixed recording id derived from the file's purpose, no recording properties
(they carry the wall-clock start time) and neither the ``log_time`` nor ``log_tick`` timeline,
so the *content* (entities, time points, values) is the same for the same inputs. Rerun's
internal row and chunk ids embed a clock, so the bytes of two runs differ; the MCAP export is
the byte-for-byte reproducible artefact.

Entities (world frame, metres): ``world/robot/<body>`` (per-body transforms) with the Menagerie
visual meshes below them, ``world/shelf``, ``world/pedestal``, ``world/camera`` (pinhole with
the 60 x 80 depth image), ``world/flange_path``; plots under ``plots/q``, ``plots/qd``,
``plots/qdd`` (per joint, with the limits) on the ``time`` timeline, and the joint and latent
paths per waypoint under ``path/joint`` and ``path/latent`` on the ``waypoint`` timeline and,
at the times the trajectory passes the waypoints, on ``time`` too (so every plot follows the
time cursor that moves the robot). The shelf is translucent, so that paths and markers inside
or behind it stay visible.

Blueprints: the 3D view starts from a fixed eye behind the robot looking into the shelf, the
side panels start folded and the time panel as one slider on ``time``, paused.
"""

from __future__ import annotations

import numpy as np

from latentcgan.files import write_bytes
from latentcgan.world.scene import (
    CAMERA_POS,
    DEPTH_COLS,
    DEPTH_ROWS,
    JOINT_LOWER,
    JOINT_NAMES,
    JOINT_UPPER,
    PEDESTAL_HEIGHT,
    PEDESTAL_RADIUS,
    Scene,
    camera_focal_px,
    camera_frame,
    shelf_boxes,
)

APPLICATION_ID = "latentcgan"
TIMELINE = "time"  # trajectory time, seconds (duration)
WAYPOINT = "waypoint"  # index along the joint / latent path (sequence)
ROBOT = "world/robot"
SHELF = "world/shelf"
PEDESTAL = "world/pedestal"
CAMERA = "world/camera"
DEPTH = "world/camera/depth"
FLANGE_PATH = "world/flange_path"
FLANGE = "world/flange"
PLOTS = ("q", "qd", "qdd")
JOINT_COLORS = [
    [230, 25, 75],
    [60, 180, 75],
    [0, 130, 200],
    [245, 130, 48],
    [145, 30, 180],
    [70, 190, 190],
]
SHELF_COLOR = [166, 128, 89, 160]  # translucent: paths inside stay visible


def new_recording(recording_id: str):
    """A recording stream with a fixed id, no wall-clock timelines, writing into memory."""
    import rerun as rr

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id, send_properties=False)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    memory = rec.memory_recording()
    return rec, memory


def save(rec, memory, path, blueprint) -> None:
    """Send the blueprint, flush, and write the recording's bytes to ``path`` atomically."""
    rec.send_blueprint(blueprint)
    rec.flush()
    write_bytes(path, memory.drain_as_bytes())


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    wxyz = np.asarray(wxyz, dtype=float)
    return np.concatenate([wxyz[..., 1:], wxyz[..., :1]], axis=-1)


_MESHES: dict[tuple, list[tuple[str, dict]]] = {}


def robot_meshes(scene: Scene) -> list[tuple[str, dict]]:
    """(entity path, Mesh3D + local-transform arrays) of every robot visual mesh geom.

    Menagerie stores each face's corners as separate vertices; identical positions are merged
    (358k -> 64k vertices for the UR5e) and smooth vertex normals computed from the faces.
    Computed once per process (the robot is the same in every scene).
    """
    m = scene.model
    key = (int(m.nmesh), int(m.nmeshvert), int(m.nmeshface))
    if key not in _MESHES:
        _MESHES[key] = _robot_meshes(scene)
    return _MESHES[key]


def _robot_meshes(scene: Scene) -> list[tuple[str, dict]]:
    m = scene.model
    out = []
    for g in range(m.ngeom):
        body = m.geom_bodyid[g]
        if body not in scene.robot_bodies or m.geom_dataid[g] < 0 or m.geom_contype[g] != 0:
            continue
        mesh = m.geom_dataid[g]
        va, vn = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
        fa, fn = m.mesh_faceadr[mesh], m.mesh_facenum[mesh]
        vert = m.mesh_vert[va : va + vn].astype(np.float64)
        faces = m.mesh_face[fa : fa + fn]
        unique, inverse = np.unique(np.round(vert, 7), axis=0, return_inverse=True)
        faces = inverse.reshape(-1)[faces]
        tri = unique[faces]  # (F, 3, 3)
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        vnormal = np.zeros_like(unique)
        for k in range(3):
            np.add.at(vnormal, faces[:, k], normal)
        vnormal /= np.maximum(np.linalg.norm(vnormal, axis=1, keepdims=True), 1e-12)
        matid = m.geom_matid[g]
        rgba = m.mat_rgba[matid] if matid >= 0 else m.geom_rgba[g]
        out.append(
            (
                f"{ROBOT}/{m.body(body).name}/mesh_{g}",
                {
                    "vertices": unique.astype(np.float32),
                    "faces": faces.astype(np.uint32),
                    "normals": vnormal.astype(np.float32),
                    "color": (np.asarray(rgba) * 255).round().astype(np.uint8),
                    "pos": m.geom_pos[g].copy(),
                    "xyzw": _xyzw(m.geom_quat[g]),
                },
            )
        )
    return out


def log_robot_meshes(rec, scene: Scene) -> None:
    """The robot's visual meshes, static, each below its body's entity."""
    import rerun as rr

    for path, mesh in robot_meshes(scene):
        rec.log(
            path,
            rr.Transform3D(translation=mesh["pos"], quaternion=mesh["xyzw"]),
            rr.Mesh3D(
                vertex_positions=mesh["vertices"],
                triangle_indices=mesh["faces"],
                vertex_normals=mesh["normals"],
                albedo_factor=mesh["color"],
            ),
            static=True,
        )


def body_poses(scene: Scene, positions: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Body name -> (positions (T, 3), xyzw quaternions (T, 4)) along joint samples (T, 6)."""
    names = [scene.model.body(b).name for b in scene.robot_bodies]
    pos = {n: np.empty((len(positions), 3)) for n in names}
    quat = {n: np.empty((len(positions), 4)) for n in names}
    for k, theta in enumerate(positions):
        for n, (p, q) in scene.body_poses(theta).items():
            pos[n][k] = p
            quat[n][k] = _xyzw(q)
    return {n: (pos[n], quat[n]) for n in names}


def log_robot_posture(rec, scene: Scene, theta: np.ndarray) -> None:
    """The robot at one posture (static body transforms)."""
    import rerun as rr

    for name, (p, q) in body_poses(scene, np.atleast_2d(theta)).items():
        rec.log(f"{ROBOT}/{name}", rr.Transform3D(translation=p[0], quaternion=q[0]), static=True)


def log_robot_motion(rec, scene: Scene, time: np.ndarray, positions: np.ndarray) -> None:
    """Body transforms and the flange position along a trajectory on the ``time`` timeline."""
    import rerun as rr

    index = [rr.TimeColumn(TIMELINE, duration=time)]
    for name, (p, q) in body_poses(scene, positions).items():
        rr.send_columns(
            f"{ROBOT}/{name}",
            indexes=index,
            columns=rr.Transform3D.columns(translation=p, quaternion=q),
            recording=rec,
        )
    flange = scene.flange_position(positions)
    rr.send_columns(
        FLANGE,
        indexes=index,
        columns=rr.Points3D.columns(positions=flange, radii=np.full(len(flange), 0.012)),
        recording=rec,
    )


def log_shelf(rec, scene: Scene) -> None:
    """Shelf panels and pedestal at the scene's condition (static)."""
    import rerun as rr

    boxes = shelf_boxes(scene.condition)
    rec.log(
        SHELF,
        rr.Boxes3D(
            centers=[c for c, _ in boxes.values()],
            half_sizes=[h for _, h in boxes.values()],
            colors=[SHELF_COLOR] * len(boxes),
            labels=list(boxes),
            fill_mode="solid",
        ),
        static=True,
    )
    h = PEDESTAL_HEIGHT
    rec.log(
        PEDESTAL,
        rr.Cylinders3D(
            lengths=[h], radii=[PEDESTAL_RADIUS], centers=[[0.0, 0.0, h / 2]], colors=[[77] * 3]
        ),
        static=True,
    )


def log_depth_image(rec, depth: np.ndarray) -> None:
    """The 60 x 80 condition image seen by the networks, as a pinhole camera in the world."""
    import rerun as rr

    rot = camera_frame()  # columns: right, down, forward (Rerun's RDF camera convention)
    rec.log(CAMERA, rr.Transform3D(translation=CAMERA_POS, mat3x3=rot), static=True)
    rec.log(
        CAMERA,
        rr.Pinhole(
            focal_length=float(camera_focal_px()),
            width=DEPTH_COLS,
            height=DEPTH_ROWS,
            camera_xyz=rr.ViewCoordinates.RDF,
            image_plane_distance=0.3,
        ),
        static=True,
    )
    # pixel value 0..1 = hit x mapped from [0.40, 0.90] m (not a distance along the ray, so not
    # a DepthImage that Rerun would back-project): shown as the grey image the networks see
    grey = np.round(np.clip(np.asarray(depth, dtype=np.float64), 0.0, 1.0) * 255).astype(np.uint8)
    rec.log(DEPTH, rr.Image(grey, color_model="L"), static=True)


def path_index(n: int, time: np.ndarray | None = None) -> list:
    """Index columns of a per-waypoint series: the ``waypoint`` timeline, and the ``time``
    timeline too when the waypoints have times (an episode's nominal timing), so that its plots
    are not empty while the time cursor moves the robot."""
    import rerun as rr

    index = [rr.TimeColumn(WAYPOINT, sequence=np.arange(n))]
    if time is not None:
        index.append(rr.TimeColumn(TIMELINE, duration=np.asarray(time, dtype=float)))
    return index


def _log_series(rec, prefix: str, names, values: np.ndarray, index: list) -> None:
    """One scalar series per column of ``values`` (N, k), ``prefix/<name>``, joint colours."""
    import rerun as rr

    for j, name in enumerate(names):
        rr.send_columns(
            f"{prefix}/{name}",
            indexes=index,
            columns=rr.Scalars.columns(scalars=values[:, j]),
            recording=rec,
        )
        rec.log(
            f"{prefix}/{name}",
            rr.SeriesLines(colors=[JOINT_COLORS[j]], names=[name]),
            static=True,
        )


def log_joint_path(
    rec, scene: Scene, path: np.ndarray, label: str = "joint", time: np.ndarray | None = None
) -> None:
    """A joint path (W, 6): per-joint values on the ``waypoint`` timeline (and on ``time`` at
    the waypoints' ``time``, when given) and its flange line."""
    import rerun as rr

    path = np.atleast_2d(path)
    index = path_index(len(path), time)
    _log_series(rec, f"path/{label}", JOINT_NAMES, path, index)
    flange = scene.flange_position(path)
    rec.log(
        f"{FLANGE_PATH}/{label}",
        rr.LineStrips3D([flange], radii=[0.004], colors=[[255, 200, 0]]),
        static=True,
    )


def passing_times(traj, path: np.ndarray, tolerance: float = 0.02) -> np.ndarray:
    """The time (s) at which ``traj`` passes each waypoint of ``path`` (W, 6), in order.

    TOPP-RA's curve runs through every waypoint, so some 500 Hz sample lies within a few mrad of
    each: the closest sample of the first approach within ``tolerance`` rad (max over joints)
    after the previous waypoint's, else the closest remaining one. With these times the paths'
    plots share the ``time`` timeline with the moving robot."""
    position = np.asarray(traj.position)
    out, k = [], 0
    for w in np.atleast_2d(path):
        d = np.abs(position[k:] - w).max(axis=1)
        near = np.flatnonzero(d <= tolerance)
        if len(near):
            j = int(near[0])
            while j + 1 < len(d) and d[j + 1] <= d[j]:
                j += 1
        else:
            j = int(np.argmin(d))
        k += j
        out.append(float(traj.time[k]))
    return np.array(out)


def log_latent_path(rec, latent: np.ndarray, time: np.ndarray | None = None) -> None:
    """The latent path (W, 6) in [0, 1]^6 on the ``waypoint`` timeline (and ``time``, given)."""

    latent = np.atleast_2d(latent)
    index = path_index(len(latent), time)
    _log_series(rec, "path/latent", [f"z{j + 1}" for j in range(latent.shape[1])], latent, index)


def log_trajectory_plots(rec, traj) -> None:
    """q, q̇, q̈ per joint on the ``time`` timeline, with the limits as grey lines."""
    import rerun as rr

    index = [rr.TimeColumn(TIMELINE, duration=traj.time)]
    ends = [rr.TimeColumn(TIMELINE, duration=[traj.time[0], traj.time[-1]])]
    series = {"q": traj.position, "qd": traj.velocity, "qdd": traj.acceleration}
    bounds = {
        "q": (JOINT_LOWER, JOINT_UPPER),
        "qd": (-traj.velocity_limit, traj.velocity_limit),
        "qdd": (-traj.acceleration_limit, traj.acceleration_limit),
    }
    for kind, values in series.items():
        for j, name in enumerate(JOINT_NAMES):
            entity = f"plots/{kind}/{name}"
            rr.send_columns(
                entity,
                indexes=index,
                columns=rr.Scalars.columns(scalars=values[:, j]),
                recording=rec,
            )
            rec.log(entity, rr.SeriesLines(colors=[JOINT_COLORS[j]], names=[name]), static=True)
        lo, hi = bounds[kind]
        # joint ranges differ per joint; the speed and acceleration limits are the same
        limits = (
            {"lower": lo.min(), "upper": hi.max()}
            if kind != "q"
            else {"lower": lo[0], "upper": hi[0]}
        )
        for side, value in limits.items():
            entity = f"plots/{kind}/limit_{side}"
            rr.send_columns(
                entity,
                indexes=ends,
                columns=rr.Scalars.columns(scalars=[value, value]),
                recording=rec,
            )
            label = f"{side} limit" + (" (joint 1)" if kind == "q" else "")
            rec.log(entity, rr.SeriesLines(colors=[[128, 128, 128]], names=[label]), static=True)


#: Where the 3D views' eye starts: behind and to the right of the robot, above the pedestal,
#: looking into the shelf's open side (the robot and its whole workspace in view).
EYE_POSITION = (-1.05, -1.25, 1.35)
EYE_TARGET = (0.45, 0.0, 0.5)


def _scene_views():
    import rerun.blueprint as rrb

    eye = rrb.EyeControls3D(position=EYE_POSITION, look_target=EYE_TARGET, eye_up=(0.0, 0.0, 1.0))
    return (
        rrb.Spatial3DView(origin="world", name="UR5e and shelf", eye_controls=eye),
        rrb.Spatial2DView(origin=CAMERA, name="condition (depth image)"),
    )


def panels(timeline: str | None = TIMELINE) -> tuple:
    """Side panels folded (a click opens them), the time panel as one slider on ``timeline``."""
    import rerun.blueprint as rrb

    return (
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=timeline, play_state="paused"),
    )


def trajectory_blueprint(has_latent: bool):
    """3D scene on the left above the depth image and the paths; q, q̇, q̈ with their limits
    stacked on the right, all on the ``time`` timeline."""
    import rerun.blueprint as rrb

    view3d, view2d = _scene_views()
    quiet = rrb.PlotLegend(visible=False)  # the joints' colours are those of q's legend
    path_views = [
        rrb.TimeSeriesView(
            origin="path/joint", name="joint path (rad), waypoints", plot_legend=quiet
        )
    ]
    if has_latent:
        path_views.append(
            rrb.TimeSeriesView(origin="path/latent", name="latent path", plot_legend=quiet)
        )
    legend = rrb.PlotLegend(corner="LeftBottom", visible=True)
    plots = [
        rrb.TimeSeriesView(origin="plots/q", name="q (rad)", plot_legend=legend),
        rrb.TimeSeriesView(
            origin="plots/qd", name="q̇ (rad/s)", plot_legend=rrb.PlotLegend(visible=False)
        ),
        rrb.TimeSeriesView(
            origin="plots/qdd", name="q̈ (rad/s²)", plot_legend=rrb.PlotLegend(visible=False)
        ),
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                view3d,
                rrb.Horizontal(view2d, rrb.Tabs(*path_views, name="paths")),
                row_shares=[3, 1],
            ),
            rrb.Vertical(*plots),
            column_shares=[3, 2],
        ),
        *panels(),
    )


def scene_blueprint():
    """3D scene beside the depth image."""
    import rerun.blueprint as rrb

    view3d, view2d = _scene_views()
    return rrb.Blueprint(rrb.Horizontal(view3d, view2d, column_shares=[3, 1]), *panels(None))


def record_scene(
    path, scene: Scene, theta: np.ndarray, depth: np.ndarray, recording_id: str
) -> None:
    """Write an ``.rrd`` of the scene: robot meshes at ``theta``, shelf, depth image."""
    rec, memory = new_recording(recording_id)
    log_robot_meshes(rec, scene)
    log_robot_posture(rec, scene, theta)
    log_shelf(rec, scene)
    log_depth_image(rec, depth)
    save(rec, memory, path, scene_blueprint())


def record_trajectory(
    path,
    scene: Scene,
    traj,
    joint_path: np.ndarray,
    depth: np.ndarray,
    recording_id: str,
    latent_path: np.ndarray | None = None,
) -> None:
    """Write an ``.rrd`` of a planned trajectory: moving robot, shelf, depth image, paths, plots."""
    rec, memory = new_recording(recording_id)
    log_robot_meshes(rec, scene)
    log_shelf(rec, scene)
    log_depth_image(rec, depth)
    log_robot_motion(rec, scene, traj.time, traj.position)
    times = passing_times(traj, joint_path)
    log_joint_path(rec, scene, joint_path, time=times)
    if latent_path is not None and len(latent_path) == len(joint_path):
        log_latent_path(rec, latent_path, time=times)
    elif latent_path is not None:
        log_latent_path(rec, latent_path)
    log_trajectory_plots(rec, traj)
    save(rec, memory, path, trajectory_blueprint(latent_path is not None))
