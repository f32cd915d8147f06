"""MCAP export: every topic decodes, the points are the samples, bytes repeat, the URDF is the
scene's robot, and Rerun's own MCAP reader opens the file."""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET
from collections import defaultdict

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from latentcgan.config import TrajectoryParams
from latentcgan.motion.trajectory import time_parameterise
from latentcgan.planning.repair import plan_ompl
from latentcgan.recording.trajectory_mcap import (
    TOPICS,
    ExportInfo,
    export_mcap,
    mcap_bytes,
    robot_urdf,
)
from latentcgan.world.scene import JOINT_NAMES

START = np.array([0.9413, -1.2464, 1.6022, -0.5386, 2.5371, -2.1708])
GOAL = np.array([-0.9527, -1.0745, -0.0377, 0.1396, -0.1317, 0.2585])


@pytest.fixture(scope="module")
def traj(scene):
    path = plan_ompl(scene, START, GOAL, "rrtconnect", timeout_s=20.0, seed=0).path
    return time_parameterise(scene, path, TrajectoryParams())


@pytest.fixture(scope="module")
def data(scene, traj):
    return mcap_bytes(scene, traj, ExportInfo("rrtconnect", "none", {"note": "test"}))


def _decoded(data: bytes):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    reader = make_reader(io.BytesIO(data), decoder_factories=[DecoderFactory()])
    messages = defaultdict(list)
    for schema, channel, message, decoded in reader.iter_decoded_messages():
        messages[channel.topic].append((schema.name, message, decoded))
    return messages, {m.name: m.metadata for m in reader.iter_metadata()}


def test_every_topic_decodes_with_full_ros2_type_names(data, traj):
    messages, _ = _decoded(data)
    types = {topic: msgs[0][0] for topic, msgs in messages.items()}
    assert types == {
        "/robot_description": "std_msgs/msg/String",
        "/shelf": "foxglove_msgs/msg/SceneUpdate",
        "/planned_trajectory": "trajectory_msgs/msg/JointTrajectory",
        "/joint_states": "sensor_msgs/msg/JointState",
        "/tf": "tf2_msgs/msg/TFMessage",
    }
    assert set(TOPICS.values()) == set(types)
    n = len(traj.time)
    assert len(messages["/joint_states"]) == n and len(messages["/tf"]) == n
    shelf = messages["/shelf"][0][2]
    assert len(shelf.entities[0].cubes) == 6  # left, right, back, top, bottom, centre board


def test_joint_trajectory_points_equal_the_samples(data, traj):
    messages, _ = _decoded(data)
    ((_, _, jt),) = messages["/planned_trajectory"]
    assert list(jt.joint_names) == list(JOINT_NAMES)
    assert len(jt.points) == len(traj.time)
    pos = np.array([p.positions for p in jt.points])
    vel = np.array([p.velocities for p in jt.points])
    acc = np.array([p.accelerations for p in jt.points])
    t = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in jt.points])
    assert np.array_equal(pos, traj.position)
    assert np.array_equal(vel, traj.velocity)
    assert np.array_equal(acc, traj.acceleration)
    assert np.allclose(t, traj.time, atol=1e-9)
    # joint states carry the same positions, stamped with the trajectory's own time
    js = messages["/joint_states"]
    assert np.array_equal(np.array([m[2].position for m in js]), traj.position)
    assert [m[1].log_time for m in js] == [round(x * 1e9) for x in traj.time]


def test_tf_chain_reproduces_the_scene_forward_kinematics(scene, data, traj):
    messages, _ = _decoded(data)
    for k in (0, len(traj.time) // 2, len(traj.time) - 1):
        frames = {"world": (np.zeros(3), Rotation.identity())}
        for tf in messages["/tf"][k][2].transforms:  # parents come before children
            p, r = frames[tf.header.frame_id]
            t, q = tf.transform.translation, tf.transform.rotation
            frames[tf.child_frame_id] = (
                p + r.apply([t.x, t.y, t.z]),
                r * Rotation.from_quat([q.x, q.y, q.z, q.w]),
            )
        pos, rot = scene.flange_pose(traj.position[k])
        assert np.allclose(frames["flange"][0], pos, atol=1e-9)
        assert np.allclose(frames["flange"][1].as_matrix(), rot, atol=1e-9)


def test_metadata_names_condition_planner_objective_limits_and_version(data):
    _, meta = _decoded(data)
    info = meta["latentcgan"]
    assert info["condition_xyh_m"] == "0.65,0,0.55"
    assert info["planner"] == "rrtconnect" and info["objective"] == "none"
    assert info["velocity_limit_rad_s"].split(",")[0] == "3.14159265"
    assert info["acceleration_limit_rad_s2"].split(",")[0] == "5"
    assert info["latentcgan_version"] and info["note"] == "test"


def test_same_inputs_give_identical_bytes(scene, traj, data, tmp_path):
    assert mcap_bytes(scene, traj, ExportInfo("rrtconnect", "none", {"note": "test"})) == data
    export_mcap(tmp_path / "a.mcap", scene, traj, ExportInfo("rrtconnect"), TrajectoryParams())
    export_mcap(tmp_path / "b.mcap", scene, traj, ExportInfo("rrtconnect"), TrajectoryParams())
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()


def _urdf_fk(root: ET.Element, q: np.ndarray) -> dict[str, tuple[np.ndarray, Rotation]]:
    """Independent forward kinematics from the URDF text: origins (xyz, rpy), axes, angles."""
    frames = {"world": (np.zeros(3), Rotation.identity())}
    joints = root.findall("joint")
    while len(frames) < len(joints) + 1:
        for j in joints:
            parent, child = j.find("parent").get("link"), j.find("child").get("link")
            if parent not in frames or child in frames:
                continue
            o = j.find("origin")
            xyz = np.array([float(v) for v in o.get("xyz").split()])
            rpy = [float(v) for v in o.get("rpy").split()]
            p, r = frames[parent]
            r_child = r * Rotation.from_euler("xyz", rpy)
            if j.get("type") == "revolute":
                axis = np.array([float(v) for v in j.find("axis").get("xyz").split()])
                r_child = r_child * Rotation.from_rotvec(axis * q[JOINT_NAMES.index(j.get("name"))])
            frames[child] = (p + r.apply(xyz), r_child)
    return frames


def test_urdf_is_the_scene_robot_with_primitive_geometry(scene):
    text = robot_urdf(scene)
    root = ET.fromstring(text)
    revolute = [j.get("name") for j in root.findall("joint") if j.get("type") == "revolute"]
    assert revolute == list(JOINT_NAMES)
    assert "mesh" not in text  # renders without external files
    assert len(root.findall(".//visual")) >= 10
    rng = np.random.default_rng(0)
    for q in rng.uniform(-1.5, 1.5, size=(5, 6)):
        frames = _urdf_fk(root, q)
        for body, (pos, wxyz) in scene.body_poses(q).items():
            assert np.allclose(frames[body][0], pos, atol=1e-7), body
            r = Rotation.from_quat([wxyz[1], wxyz[2], wxyz[3], wxyz[0]])
            assert np.allclose(frames[body][1].as_matrix(), r.as_matrix(), atol=1e-7), body


def test_rerun_reads_the_urdf_and_the_mcap(scene, data, tmp_path):
    import rerun as rr

    (tmp_path / "ur5e.urdf").write_text(robot_urdf(scene))
    tree = rr.urdf.UrdfTree.from_file_path(tmp_path / "ur5e.urdf")
    names = [j.name for j in tree.joints() if j.joint_type == "revolute"]
    assert names == list(JOINT_NAMES)
    (tmp_path / "t.mcap").write_bytes(data)
    reader = rr.chunk.McapReader(tmp_path / "t.mcap")
    channels = {c.topic: c.schema.name for c in reader.info().channels}
    assert channels["/tf"] == "tf2_msgs/msg/TFMessage"
    entities = {c.entity_path for c in reader.stream().to_chunks()}
    # Rerun decodes the messages and builds the robot from /robot_description
    assert "/joint_states/position" in entities and "/tf" in entities
    assert any(e.startswith("/ur5e/visual_geometries/wrist_3_link") for e in entities)


def test_the_robot_is_drawn_once(scene, data, tmp_path):
    """Issue 25: each shape once, as <visual>: Rerun draws a URDF's collision shapes as well
    (Foxglove too, in its collision display mode), and they were the same primitives."""
    import rerun as rr

    root = ET.fromstring(robot_urdf(scene))
    assert root.findall(".//collision") == []
    shapes = [ET.tostring(v.find("geometry")) for v in root.findall(".//visual")]
    per_link = [len(link.findall("visual")) for link in root.findall("link")]
    assert len(shapes) >= 10 and max(per_link) >= 3  # capsules: a cylinder and two spheres
    (tmp_path / "t.mcap").write_bytes(data)
    chunks = rr.chunk.McapReader(tmp_path / "t.mcap").stream().to_chunks()
    entities = {c.entity_path for c in chunks}
    drawn = {e.split("/")[2] for e in entities if e.startswith("/ur5e/") and "geometries" in e}
    assert drawn == {"visual_geometries"}, sorted(entities)
