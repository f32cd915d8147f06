"""What the Rerun viewer is given: per-waypoint plots on the robot's ``time`` timeline, the
colliding posture under the cursor marked, and a blueprint that starts on ``time`` with the 3D
view's eye set (the screenshots themselves need a viewer: ``make screenshots``, not CI)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from latentcgan.recording import episode_recordings as erec
from latentcgan.recording import rerun_recordings as rrec
from latentcgan.recording import viewer_screenshots as shots


def _chunks(path):
    import rerun as rr

    return rr.chunk.RrdReader(str(path)).stream().to_chunks()


def test_passing_times_finds_each_waypoint_in_order():
    t = np.linspace(0.0, 2.0, 1001)
    s = np.sin(np.pi * t / 2.0)  # goes 0 -> 1 -> 0: the same posture is passed twice
    traj = SimpleNamespace(time=t, position=np.repeat(s[:, None], 6, axis=1))
    path = np.repeat(np.array([[0.0], [1.0], [0.5]]), 6, axis=1)
    times = rrec.passing_times(traj, path)
    assert np.allclose(times, [0.0, 1.0, 2.0 - 1.0 / 3.0], atol=0.01)  # 0.5 on the way back


def _episode(scene, n=12):
    start = np.array([0.0, -1.2, 1.2, -1.6, -1.57, 0.0])
    goal = np.array([0.4, -0.6, 0.9, -1.6, -1.57, 0.0])
    path = np.linspace(start, goal, n)
    colliding = np.zeros(n, dtype=bool)
    colliding[4:7] = True
    e = SimpleNamespace(
        query=3,
        depth_condition_index=0,
        latent_path=np.linspace(0.2, 0.8, n)[:, None].repeat(6, axis=1),
        joint_path=path,
        self_collision=np.zeros(n, dtype=bool),
        env_collision=np.zeros(n, dtype=bool),
        shelf_collision=colliding,
        clearance=np.where(colliding, -0.01, 0.05),
        start_error=0.01,
        goal_error=0.02,
        success=False,
        collision_free=False,
        dense_free=None,
        colliding=colliding,
    )
    info = {
        "condition": {"x": 0.65, "y": 0.0, "h": 0.55},
        "condition_index": 0,
        "split": "test",
        "mode": "matched",
        "start_region": "upper",
        "goal_region": "bottom",
    }
    return e, info


def test_episode_marks_the_colliding_posture_under_the_cursor(scene, tmp_path):
    e, info = _episode(scene)
    path = tmp_path / "evaluate_query0003.rrd"
    erec.record_episode(path, scene, e, info, scene.depth_image(), "test-episode")
    chunks = _chunks(path)
    timelines = {}
    for c in chunks:
        timelines.setdefault(str(c.entity_path), set()).update(c.timeline_names)
    assert rrec.TIMELINE in timelines[f"/{erec.COLLIDING_NOW}"]
    # the per-waypoint plots follow the time cursor too
    for entity in (
        "/path/colliding",
        "/path/clearance",
        "/path/joint/elbow_joint",
        "/path/latent/z1",
    ):
        assert {rrec.TIMELINE, rrec.WAYPOINT} <= timelines[entity], entity
    assert shots.has_collisions(path)
    assert shots.pick_episode(tmp_path) == path
    # a clean episode has no markers and is not picked for the screenshot
    clean = tmp_path / "evaluate_query0000.rrd"
    e0 = SimpleNamespace(**{**vars(e), "query": 0})
    for name in ("self_collision", "env_collision", "shelf_collision", "colliding"):
        setattr(e0, name, np.zeros(len(e.colliding), dtype=bool))
    erec.record_episode(clean, scene, e0, info, scene.depth_image(), "test-clean")
    assert not shots.has_collisions(clean)
    assert shots.pick_episode(tmp_path) == path


def test_blueprints_start_on_time_with_the_eye_set(tmp_path):
    import rerun as rr

    for blueprint in (rrec.trajectory_blueprint(True), erec.blueprint()):
        rbl = tmp_path / "b.rbl"
        blueprint.save(rrec.APPLICATION_ID, str(rbl))
        reader = rr.chunk.RrdReader(str(rbl))
        chunks = reader.stream(store=reader.blueprints()[0]).to_chunks()
        entities = {str(c.entity_path).rsplit("/", 1)[-1] for c in chunks}
        assert {"EyeControls3D", "time_panel", "selection_panel"} <= entities
        text = " ".join(str(c) for c in chunks if str(c.entity_path) == "/time_panel")
        assert "TimePanelBlueprint:timeline" in text and "TimePanelBlueprint:play_state" in text
