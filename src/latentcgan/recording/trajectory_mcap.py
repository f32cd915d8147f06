"""MCAP export of a verified trajectory (SPEC §5): files that Foxglove and Rerun open as they are.

Topics (ROS 2 messages, CDR, full type names; no ROS install needed; encoded by ``rosbags``
serialisers generated from the definitions below, written by ``mcap``'s writer):

- ``/robot_description`` ``std_msgs/msg/String``: URDF of the scene's UR5e (primitives);
- ``/shelf`` ``foxglove_msgs/msg/SceneUpdate``: shelf panels (cubes) and pedestal (cylinder);
- ``/planned_trajectory`` ``trajectory_msgs/msg/JointTrajectory``: one message, every sample;
- ``/joint_states`` ``sensor_msgs/msg/JointState``: every sample (500 Hz);
- ``/tf`` ``tf2_msgs/msg/TFMessage``: every sample, world -> base -> ... -> flange;

plus an MCAP metadata record ``latentcgan`` (condition, planner, objective, limits, version).
Times are the trajectory's own (t = 0 at the start, as nanoseconds since the epoch 0): the wall
clock never enters the file, so the same inputs give the same bytes.

The URDF is generated from the compiled MuJoCo model: one link per robot body, the joints' axes
and rest offsets from the model, and as (visual) geometry the Menagerie collision primitives
(capsules as a cylinder and two spheres, cylinders), so it renders without external mesh files;
each shape once, as ``<visual>`` only (Rerun and Foxglove draw it once). The ``/tf``
transforms are the scene's own forward kinematics (relative body poses), so a viewer shows
exactly the postures that were collision-checked.
"""

from __future__ import annotations

import io
import warnings
from dataclasses import dataclass, field

import mujoco
import numpy as np

from latentcgan import __version__
from latentcgan.files import write_bytes
from latentcgan.motion.trajectory import PARAMETRIZERS, Trajectory, TrajectoryError, verify
from latentcgan.world.scene import (
    JOINT_LOWER,
    JOINT_NAMES,
    JOINT_UPPER,
    PEDESTAL_HEIGHT,
    PEDESTAL_RADIUS,
    Scene,
    shelf_boxes,
)

WORLD_FRAME = "world"
FLANGE_FRAME = "flange"
TOPICS = {
    "robot_description": "/robot_description",
    "shelf": "/shelf",
    "planned_trajectory": "/planned_trajectory",
    "joint_states": "/joint_states",
    "tf": "/tf",
}

# ---------------------------------------------------------------------------- message definitions
# Fields of each ROS 2 message (comments and constants of the upstream .msg files left out, field
# order and types as upstream; foxglove_msgs as released in the ROS 2 package foxglove_msgs 3.x).
_FIELDS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "std_msgs/String": "string data",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation",
    "geometry_msgs/Transform": (
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation"
    ),
    "geometry_msgs/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform"
    ),
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms",
    "sensor_msgs/JointState": (
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
        "float64[] effort"
    ),
    "trajectory_msgs/JointTrajectoryPoint": (
        "float64[] positions\nfloat64[] velocities\nfloat64[] accelerations\nfloat64[] effort\n"
        "builtin_interfaces/Duration time_from_start"
    ),
    "trajectory_msgs/JointTrajectory": (
        "std_msgs/Header header\nstring[] joint_names\n"
        "trajectory_msgs/JointTrajectoryPoint[] points"
    ),
    "foxglove_msgs/Color": "float64 r\nfloat64 g\nfloat64 b\nfloat64 a",
    "foxglove_msgs/KeyValuePair": "string key\nstring value",
    "foxglove_msgs/ArrowPrimitive": (
        "geometry_msgs/Pose pose\nfloat64 shaft_length\nfloat64 shaft_diameter\n"
        "float64 head_length\nfloat64 head_diameter\nfoxglove_msgs/Color color"
    ),
    "foxglove_msgs/CubePrimitive": (
        "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 size\nfoxglove_msgs/Color color"
    ),
    "foxglove_msgs/SpherePrimitive": (
        "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 size\nfoxglove_msgs/Color color"
    ),
    "foxglove_msgs/CylinderPrimitive": (
        "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 size\nfloat64 bottom_scale\n"
        "float64 top_scale\nfoxglove_msgs/Color color"
    ),
    "foxglove_msgs/LinePrimitive": (
        "uint8 LINE_STRIP=0\nuint8 LINE_LOOP=1\nuint8 LINE_LIST=2\nuint8 type\n"
        "geometry_msgs/Pose pose\nfloat64 thickness\nbool scale_invariant\n"
        "geometry_msgs/Point[] points\nfoxglove_msgs/Color color\nfoxglove_msgs/Color[] colors\n"
        "uint32[] indices"
    ),
    "foxglove_msgs/TriangleListPrimitive": (
        "geometry_msgs/Pose pose\ngeometry_msgs/Point[] points\nfoxglove_msgs/Color color\n"
        "foxglove_msgs/Color[] colors\nuint32[] indices"
    ),
    "foxglove_msgs/TextPrimitive": (
        "geometry_msgs/Pose pose\nbool billboard\nfloat64 font_size\nbool scale_invariant\n"
        "foxglove_msgs/Color color\nstring text"
    ),
    "foxglove_msgs/ModelPrimitive": (
        "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nfoxglove_msgs/Color color\n"
        "bool override_color\nstring url\nstring media_type\nuint8[] data"
    ),
    "foxglove_msgs/SceneEntityDeletion": (
        "builtin_interfaces/Time timestamp\nuint8 MATCHING_ID=0\nuint8 ALL=1\nuint8 type\nstring id"
    ),
    "foxglove_msgs/SceneEntity": (
        "builtin_interfaces/Time timestamp\nstring frame_id\nstring id\n"
        "builtin_interfaces/Duration lifetime\nbool frame_locked\n"
        "foxglove_msgs/KeyValuePair[] metadata\nfoxglove_msgs/ArrowPrimitive[] arrows\n"
        "foxglove_msgs/CubePrimitive[] cubes\nfoxglove_msgs/SpherePrimitive[] spheres\n"
        "foxglove_msgs/CylinderPrimitive[] cylinders\nfoxglove_msgs/LinePrimitive[] lines\n"
        "foxglove_msgs/TriangleListPrimitive[] triangles\nfoxglove_msgs/TextPrimitive[] texts\n"
        "foxglove_msgs/ModelPrimitive[] models"
    ),
    "foxglove_msgs/SceneUpdate": (
        "foxglove_msgs/SceneEntityDeletion[] deletions\nfoxglove_msgs/SceneEntity[] entities"
    ),
}


def _dependencies(name: str, seen: list[str]) -> list[str]:
    """Message types used by ``name`` (depth first, each once, in order of first use)."""
    for line in _FIELDS[name].splitlines():
        ftype = line.split()[0].removesuffix("[]")
        if "/" in ftype and ftype not in seen:
            seen.append(ftype)
            _dependencies(ftype, seen)
    return seen


def message_definition(ros_type: str) -> str:
    """Full ROS 2 definition text of ``pkg/msg/Type`` with its dependencies (``MSG:`` blocks)."""
    pkg, _, name = ros_type.split("/")
    short = f"{pkg}/{name}"
    blocks = [_FIELDS[short]]
    for dep in _dependencies(short, []):
        blocks.append(f"{'=' * 80}\nMSG: {dep}\n{_FIELDS[dep]}")
    return "\n".join(blocks) + "\n"


# ---------------------------------------------------------------------------------------- URDF
def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    return np.array([wxyz[1], wxyz[2], wxyz[3], wxyz[0]])


def _rpy(wxyz: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z) of a MuJoCo wxyz quaternion."""
    from scipy.spatial.transform import Rotation

    with warnings.catch_warnings():
        # pitch = +-90 deg (UR5e's shoulder and wrist frames): any roll/yaw split is exact
        warnings.simplefilter("ignore", UserWarning)
        return Rotation.from_quat(_xyzw(wxyz)).as_euler("xyz")


def _origin(pos, wxyz) -> str:
    xyz = " ".join(f"{v:.9g}" for v in np.asarray(pos) + 0.0)
    rpy = " ".join(f"{v:.9g}" for v in _rpy(np.asarray(wxyz)) + 0.0)
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _geometry_elements(m: mujoco.MjModel, g: int) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """URDF geometry element(s) with their (pos, wxyz) for one MuJoCo collision primitive."""
    size, pos, quat = m.geom_size[g], m.geom_pos[g], m.geom_quat[g]
    kind = m.geom_type[g]
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        r, half = size[0], size[1]
        axis = _rotate(quat, np.array([0.0, 0.0, half]))
        return [
            (f'<cylinder radius="{r:.9g}" length="{2 * half:.9g}"/>', pos, quat),
            (f'<sphere radius="{r:.9g}"/>', pos + axis, quat),
            (f'<sphere radius="{r:.9g}"/>', pos - axis, quat),
        ]
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return [(f'<cylinder radius="{size[0]:.9g}" length="{2 * size[1]:.9g}"/>', pos, quat)]
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return [(f'<sphere radius="{size[0]:.9g}"/>', pos, quat)]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        dims = " ".join(f"{2 * v:.9g}" for v in size)
        return [(f'<box size="{dims}"/>', pos, quat)]
    raise ValueError(f"collision geom {g} has a type the URDF export does not handle: {kind}")


def _rotate(wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, v, np.asarray(wxyz, dtype=float))
    return out


def robot_urdf(scene: Scene, velocity_limit: float = np.pi) -> str:
    """URDF of the scene's UR5e: MuJoCo bodies as links, their collision primitives as the
    links' ``<visual>`` geometry (no ``<collision>`` elements: the robot is drawn once).

    Frames: ``world`` -> (fixed, the pedestal offset) ``base`` -> six revolute joints named as
    in the UR ROS 2 driver -> ``wrist_3_link`` -> (fixed) ``flange`` (Menagerie's
    ``attachment_site``). Joint limits are the project's ranges (SPEC §1).
    """
    m = scene.model
    lines = ['<?xml version="1.0"?>', '<robot name="ur5e">']
    lines.append('  <material name="ur_grey"><color rgba="0.7 0.7 0.7 1"/></material>')
    lines.append('  <material name="ur_blue"><color rgba="0.49 0.678 0.8 1"/></material>')
    lines.append(f'  <link name="{WORLD_FRAME}"/>')
    joint_of_body = {int(m.jnt_bodyid[m.joint(n).id]): n for n in JOINT_NAMES}
    for b in scene.robot_bodies:
        name = m.body(b).name
        lines.append(f'  <link name="{name}">')
        material = "ur_blue" if name in ("shoulder_link", "wrist_1_link") else "ur_grey"
        for g in np.flatnonzero(m.geom_bodyid == b):
            if g not in scene.robot_collision_geoms:
                continue
            for geometry, pos, quat in _geometry_elements(m, g):
                inner = f"{_origin(pos, quat)}<geometry>{geometry}</geometry>"
                # visual only: a viewer draws the robot once (Rerun draws a URDF's visual and
                # collision shapes both; these are the same primitives)
                lines.append(f'    <visual>{inner}<material name="{material}"/></visual>')
        lines.append("  </link>")
        parent = m.body(m.body_parentid[b]).name
        parent = WORLD_FRAME if parent == "world" else parent
        origin = _origin(m.body_pos[b], m.body_quat[b])
        if b in joint_of_body:
            jname = joint_of_body[b]
            j = m.joint(jname).id
            k = JOINT_NAMES.index(jname)
            axis = " ".join(f"{v:.9g}" for v in m.jnt_axis[j] + 0.0)
            lines.append(
                f'  <joint name="{jname}" type="revolute"><parent link="{parent}"/>'
                f'<child link="{name}"/>{origin}<axis xyz="{axis}"/>'
                f'<limit lower="{JOINT_LOWER[k]:.9g}" upper="{JOINT_UPPER[k]:.9g}" '
                f'velocity="{velocity_limit:.9g}" effort="150"/></joint>'
            )
        else:
            lines.append(
                f'  <joint name="{parent}_to_{name}" type="fixed"><parent link="{parent}"/>'
                f'<child link="{name}"/>{origin}</joint>'
            )
    site = scene.flange_site
    lines.append(f'  <link name="{FLANGE_FRAME}"/>')
    flange_parent = m.body(m.site_bodyid[site]).name
    lines.append(
        f'  <joint name="flange_fixed" type="fixed"><parent link="{flange_parent}"/>'
        f'<child link="{FLANGE_FRAME}"/>{_origin(m.site_pos[site], m.site_quat[site])}</joint>'
    )
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------- messages
def _time(ns: int) -> dict:
    return {"sec": int(ns // 1_000_000_000), "nanosec": int(ns % 1_000_000_000)}


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products of wxyz quaternions (..., 4)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _trajectory_transforms(
    scene: Scene, thetas: np.ndarray
) -> tuple[list[tuple[str, str]], np.ndarray, np.ndarray]:
    """``_relative_transforms`` of every posture (T, 6) at once: the (parent, child) frame
    names (L,), translations (T, L, 3) and xyzw rotations (T, L, 4); the forward kinematics per
    posture, the relative poses vectorised."""
    m, d = scene.model, scene.data
    bodies = np.asarray(scene.robot_bodies)
    parents = m.body_parentid[bodies]
    names = [
        (WORLD_FRAME if p == 0 else m.body(p).name, m.body(b).name)
        for p, b in zip(parents, bodies, strict=True)
    ]
    xpos = np.empty((len(thetas), m.nbody, 3))
    xquat = np.empty((len(thetas), m.nbody, 4))
    qadr = scene.joint_qpos
    for k, q in enumerate(thetas):
        d.qpos[qadr] = q
        mujoco.mj_kinematics(m, d)
        xpos[k] = d.xpos
        xquat[k] = d.xquat
    inv = xquat[:, parents] * np.array([1.0, -1.0, -1.0, -1.0])  # conjugate of the parent
    delta = xpos[:, bodies] - xpos[:, parents]
    u, w = inv[..., 1:], inv[..., :1]
    t = 2.0 * np.cross(u, delta)
    pos = delta + w * t + np.cross(u, t)  # delta rotated by the parent's inverse
    quat = _quat_mul(inv, xquat[:, bodies])
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    site = scene.flange_site
    names.append((m.body(m.site_bodyid[site]).name, FLANGE_FRAME))
    pos = np.concatenate([pos, np.broadcast_to(m.site_pos[site], (len(thetas), 1, 3))], axis=1)
    quat = np.concatenate([quat, np.broadcast_to(m.site_quat[site], (len(thetas), 1, 4))], axis=1)
    return names, pos, quat[..., [1, 2, 3, 0]]


def _color(rgba) -> dict:
    return dict(zip("rgba", (float(v) for v in rgba), strict=True))


def _pose(pos, xyzw=(0.0, 0.0, 0.0, 1.0)) -> dict:
    return {
        "position": dict(zip("xyz", (float(v) for v in pos), strict=True)),
        "orientation": dict(zip("xyzw", (float(v) for v in xyzw), strict=True)),
    }


def _shelf_update(scene: Scene) -> dict:
    """SceneUpdate with the shelf panels and the pedestal, in the world frame."""
    shelf = [
        {
            "pose": _pose(c),
            "size": dict(zip("xyz", (2 * float(v) for v in h), strict=True)),
            "color": _color([0.65, 0.5, 0.35, 1.0]),
        }
        for c, h in shelf_boxes(scene.condition).values()
    ]
    pedestal = {
        "pose": _pose([0.0, 0.0, PEDESTAL_HEIGHT / 2]),
        "size": {"x": 2 * PEDESTAL_RADIUS, "y": 2 * PEDESTAL_RADIUS, "z": PEDESTAL_HEIGHT},
        "bottom_scale": 1.0,
        "top_scale": 1.0,
        "color": _color([0.3, 0.3, 0.3, 1.0]),
    }
    c = scene.condition
    entity = {
        "timestamp": _time(0),
        "frame_id": WORLD_FRAME,
        "lifetime": _time(0),
        "frame_locked": False,
        "metadata": [{"key": "condition", "value": f"{c.x:.6g},{c.y:.6g},{c.h:.6g}"}],
    }
    return {
        "deletions": [],
        "entities": [
            {**entity, "id": "shelf", "cubes": shelf},
            {**entity, "id": "pedestal", "cylinders": [pedestal]},
        ],
    }


@dataclass(frozen=True)
class ExportInfo:
    """What the metadata record says about a trajectory (all strings in the file)."""

    planner: str
    objective: str = "none"
    extra: dict[str, str] = field(default_factory=dict)


_SCHEMAS = {
    "string": "std_msgs/msg/String",
    "scene": "foxglove_msgs/msg/SceneUpdate",
    "trajectory": "trajectory_msgs/msg/JointTrajectory",
    "joint_state": "sensor_msgs/msg/JointState",
    "tf": "tf2_msgs/msg/TFMessage",
}
_TOPIC_TYPES = {
    "robot_description": "string",
    "shelf": "scene",
    "planned_trajectory": "trajectory",
    "joint_states": "joint_state",
    "tf": "tf",
}
_DTYPES = {
    "float64": np.float64,
    "float32": np.float32,
    "uint32": np.uint32,
    "int32": np.int32,
    "uint8": np.uint8,
    "int8": np.int8,
    "bool": np.bool_,
}
_typestore_cache: list = []


def typestore():
    """A ``rosbags`` typestore holding exactly the message definitions above (``_FIELDS``).

    The CDR encoder is generated from the same text that is written as each channel's schema,
    so what a reader decodes with the schema is what was encoded.
    """
    if not _typestore_cache:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        store = get_typestore(Stores.EMPTY)
        types = {}
        for short, text in _FIELDS.items():
            pkg, name = short.split("/")
            types.update(get_types_from_msg(text, f"{pkg}/msg/{name}"))
        store.register(types)
        _typestore_cache.append(store)
    return _typestore_cache[0]


def _message(store, typename: str, value: dict):
    """A rosbags message object of ``typename`` from a dict; missing fields get ROS defaults."""
    from rosbags.typesys.base import Nodetype

    cls = store.types[typename]
    kwargs = {}
    for name, (node, spec) in store.fielddefs[typename][1]:
        v = value.get(name)
        if node == Nodetype.BASE:
            base = spec[0]
            if v is None:
                v = "" if base == "string" else False if base == "bool" else 0
            kwargs[name] = v
        elif node == Nodetype.NAME:
            kwargs[name] = _message(store, spec, v or {})
        else:  # sequence or array
            (sub_node, sub_spec), _ = spec
            v = [] if v is None else v
            if sub_node == Nodetype.NAME:
                kwargs[name] = [_message(store, sub_spec, item) for item in v]
            elif sub_spec[0] == "string":
                kwargs[name] = list(v)
            else:
                kwargs[name] = np.asarray(v, dtype=_DTYPES[sub_spec[0]])
    return cls(**kwargs)


def mcap_bytes(scene: Scene, traj: Trajectory, info: ExportInfo) -> bytes:
    """The MCAP file of a trajectory at the scene's current condition (deterministic bytes).

    Messages are CDR-encoded by ``rosbags`` (generated serialisers, from the definitions above)
    and written with ``mcap``'s writer, profile ``ros2``, one schema and channel per topic.
    """
    from mcap.well_known import SchemaEncoding
    from mcap.writer import CompressionType, Writer

    store = typestore()
    types = store.types
    serialize = store.serialize_cdr
    buf = io.BytesIO()
    writer = Writer(buf, compression=CompressionType.ZSTD)
    writer.start(profile="ros2", library=f"latentcgan {__version__}")
    # one schema per message type, one channel per topic (keys of TOPICS and _TOPIC_TYPES)
    schemas = {
        key: writer.register_schema(
            ros_type, SchemaEncoding.ROS2, message_definition(ros_type).encode()
        )
        for key, ros_type in _SCHEMAS.items()
    }
    channels = {
        topic: writer.register_channel(TOPICS[topic], "cdr", schemas[key])
        for topic, key in _TOPIC_TYPES.items()
    }

    def write(topic: str, message, ns: int, sequence: int = 0) -> None:
        data = bytes(serialize(message, _SCHEMAS[_TOPIC_TYPES[topic]]))
        writer.add_message(channels[topic], ns, data, ns, sequence)

    Time = types["builtin_interfaces/msg/Time"]
    Duration = types["builtin_interfaces/msg/Duration"]
    Header = types["std_msgs/msg/Header"]
    stamps = [int(round(t * 1e9)) for t in traj.time]
    description = {"data": robot_urdf(scene, float(traj.velocity_limit.max()))}
    write("robot_description", _message(store, _SCHEMAS["string"], description), 0)
    write("shelf", _message(store, _SCHEMAS["scene"], _shelf_update(scene)), 0)
    Point = types["trajectory_msgs/msg/JointTrajectoryPoint"]
    no_effort = np.zeros(0)
    points = [
        Point(
            positions=traj.position[k],
            velocities=traj.velocity[k],
            accelerations=traj.acceleration[k],
            effort=no_effort,
            time_from_start=Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
        )
        for k, ns in enumerate(stamps)
    ]
    trajectory = types[_SCHEMAS["trajectory"]](
        header=Header(stamp=Time(sec=0, nanosec=0), frame_id=WORLD_FRAME),
        joint_names=list(JOINT_NAMES),
        points=points,
    )
    write("planned_trajectory", trajectory, 0)
    JointState = types[_SCHEMAS["joint_state"]]
    TFMessage = types[_SCHEMAS["tf"]]
    Stamped = types["geometry_msgs/msg/TransformStamped"]
    Transform = types["geometry_msgs/msg/Transform"]
    Vector3 = types["geometry_msgs/msg/Vector3"]
    Quaternion = types["geometry_msgs/msg/Quaternion"]
    names = list(JOINT_NAMES)
    frames, tf_pos, tf_quat = _trajectory_transforms(scene, traj.position)
    tf_pos, tf_quat = tf_pos.tolist(), tf_quat.tolist()
    position = np.ascontiguousarray(traj.position, dtype=np.float64)
    velocity = np.ascontiguousarray(traj.velocity, dtype=np.float64)
    for k, ns in enumerate(stamps):
        stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        state = JointState(
            header=Header(stamp=stamp, frame_id=WORLD_FRAME),
            name=names,
            position=position[k],
            velocity=velocity[k],
            effort=no_effort,
        )
        write("joint_states", state, ns, k)
        transforms = [
            Stamped(
                header=Header(stamp=stamp, frame_id=parent),
                child_frame_id=child,
                transform=Transform(
                    translation=Vector3(x=pos[0], y=pos[1], z=pos[2]),
                    rotation=Quaternion(x=quat[0], y=quat[1], z=quat[2], w=quat[3]),
                ),
            )
            for (parent, child), pos, quat in zip(frames, tf_pos[k], tf_quat[k], strict=True)
        ]
        write("tf", TFMessage(transforms=transforms), ns, k)
    writer.add_metadata("latentcgan", metadata(scene, traj, info))
    writer.finish()
    return buf.getvalue()


def _timing(traj: Trajectory) -> str:
    """The toppra parametrizer, or the jerk-limited timing's box filters (objective jerk)."""
    if traj.parametrizer in PARAMETRIZERS:
        return PARAMETRIZERS[traj.parametrizer]
    widths = " + ".join(f"{w:g}" for w in traj.jerk_filter_s)
    return f"jerk-limited: s(t) through box filters of {widths} s"


def metadata(scene: Scene, traj: Trajectory, info: ExportInfo) -> dict[str, str]:
    """The key-value pairs of the file's ``latentcgan`` metadata record."""
    c = scene.condition
    out = {
        "condition_xyh_m": f"{c.x:.6g},{c.y:.6g},{c.h:.6g}",
        "planner": info.planner,
        "objective": info.objective,
        "velocity_limit_rad_s": ",".join(f"{v:.9g}" for v in traj.velocity_limit),
        "acceleration_limit_rad_s2": ",".join(f"{v:.9g}" for v in traj.acceleration_limit),
        "sample_rate_hz": f"{traj.sample_rate_hz:.9g}",
        "duration_s": f"{traj.duration:.9g}",
        "samples": str(len(traj.time)),
        "clearance_margin_m": f"{traj.clearance_margin:.9g}",
        "joint_names": ",".join(JOINT_NAMES),
        "time_parameterisation": (
            f"toppra TOPP-RA on a {traj.curve} through {len(traj.knots)} knots, "
            f"{_timing(traj)}, limits, collisions and clearance verified "
            "on the samples"
        ),
        "latentcgan_version": __version__,
    }
    out.update({k: str(v) for k, v in info.extra.items()})
    return out


def export_bytes(scene: Scene, traj: Trajectory, info: ExportInfo, params) -> bytes:
    """Verify ``traj`` (``trajectory.verify`` with ``params``) and return its MCAP bytes.

    Raises :class:`TrajectoryError` when the trajectory fails a check: it is never exported.
    """
    problems = verify(scene, traj, traj.position[0], traj.position[-1], params)
    if problems:
        raise TrajectoryError(f"not exported: {'; '.join(problems)}")
    return mcap_bytes(scene, traj, info)


def export_mcap(path, scene: Scene, traj: Trajectory, info: ExportInfo, params) -> None:
    """Verify ``traj`` and write its MCAP file atomically (nothing is written on failure)."""
    write_bytes(path, export_bytes(scene, traj, info, params))
