"""One query end to end at the corners of the condition grid: planned, timed, verified, exported."""

from __future__ import annotations

import numpy as np
import pytest

from latentcgan.config import PlanParams, TrajectoryParams
from latentcgan.errors import InputError
from latentcgan.motion.solve import solve_query
from latentcgan.motion.trajectory import verify
from latentcgan.recording.trajectory_mcap import ExportInfo, export_bytes
from latentcgan.world.conditions import H_VALUES, X_VALUES, Y_VALUES
from latentcgan.world.regions import sample_region_postures
from latentcgan.world.scene import Condition, Scene

CORNERS = [
    Condition(float(X_VALUES[0]), float(Y_VALUES[0]), float(H_VALUES[0])),
    Condition(float(X_VALUES[-1]), float(Y_VALUES[-1]), float(H_VALUES[-1])),
]


@pytest.mark.parametrize("condition", CORNERS, ids=["low-corner", "high-corner"])
def test_rrtconnect_query_gives_a_verified_exportable_trajectory(condition):
    scene = Scene(condition)
    start, goal = sample_region_postures(scene, ["bottom", "right"], np.random.default_rng(3))
    sol = solve_query(scene, start, goal, "rrtconnect", params=PlanParams(timeout_s=20.0))
    params = TrajectoryParams()
    assert verify(scene, sol.trajectory, start, goal, params) == []
    assert sol.min_clearance >= 0 and sol.cag_repaired is None
    assert "RRT-Connect" in sol.summary() and "peak speed" in sol.summary()
    assert len(export_bytes(scene, sol.trajectory, ExportInfo("rrtconnect"), params)) > 10_000


def test_the_summary_says_a_direct_restart_started_over_and_a_repair_repaired():
    """Session 15: a latent plan whose policy went straight to RRT-Connect printed "repaired N
    colliding stretch(es)"; it repaired nothing and says so."""
    import dataclasses

    scene = Scene(CORNERS[0])
    start, goal = sample_region_postures(scene, ["bottom", "right"], np.random.default_rng(3))
    sol = solve_query(scene, start, goal, "rrtconnect", params=PlanParams(timeout_s=20.0))
    direct = dataclasses.replace(
        sol,
        planner="latent",
        cag_repaired=True,
        cag_stretches=3,
        plan_status="direct RRT-Connect after 3 stretches spanning 0.67 rad",
    )
    assert direct.restarted  # read from plan_status
    line = next(x for x in direct.summary().splitlines() if x.startswith("CAG:"))
    assert "started over (direct RRT-Connect after 3 stretches" in line
    assert "had 3 colliding stretch(es)" in line and "repaired" not in line
    repaired = dataclasses.replace(direct, plan_status="repaired")
    assert not repaired.restarted
    line = next(x for x in repaired.summary().splitlines() if x.startswith("CAG:"))
    assert "repaired 3 colliding stretch(es) with RRT-Connect" in line
    free = dataclasses.replace(direct, cag_repaired=False, cag_stretches=0, plan_status="free")
    assert "nothing to repair" in free.summary()


def test_solve_refuses_a_colliding_goal_and_a_latent_query_without_model():
    scene = Scene(CORNERS[0])
    start = sample_region_postures(scene, ["left"], np.random.default_rng(0))[0]
    with pytest.raises(InputError, match="goal posture collides"):
        solve_query(scene, start, np.zeros(6), "rrtconnect")
    with pytest.raises(InputError, match="needs a model"):
        solve_query(scene, start, start, "latent")


def test_a_timed_curve_that_collides_is_repaired_by_cag_and_retimed(monkeypatch):
    import latentcgan.motion.solve as solve
    from latentcgan.motion.trajectory import TrajectoryError, time_parameterise

    scene = Scene(CORNERS[0])
    start, goal = sample_region_postures(scene, ["bottom", "right"], np.random.default_rng(3))
    calls = []

    def flaky(scene_, path, params, **options):
        calls.append(path)
        if len(calls) == 1:  # pretend the first curve grazed the shelf
            raise TrajectoryError("collision near t = 0.1 s", samples=np.array(path))
        return time_parameterise(scene_, path, params, **options)

    monkeypatch.setattr(solve, "time_parameterise", flaky)
    sol = solve.solve_query(scene, start, goal, "rrtconnect", params=PlanParams(timeout_s=20.0))
    assert len(calls) == 2 and "CAG on the timed curve" in sol.stages
    assert sol.extra["retime_repairs"] == "1"
    assert verify(scene, sol.trajectory, start, goal, TrajectoryParams()) == []
    # without repairs allowed the error reaches the caller
    calls.clear()
    with pytest.raises(TrajectoryError):
        solve.solve_query(
            scene, start, goal, "rrtconnect", params=PlanParams(timeout_s=20.0, retime_repairs=0)
        )
