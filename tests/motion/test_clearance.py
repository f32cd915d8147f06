"""The clearance margin: every sample of a written trajectory keeps it, by an independent query.

The trajectory is planned and written by the real entry point (``latentcgan plan``); its samples
are read back from the MCAP file and every robot collision geom x obstacle geom (shelf panels,
floor, pedestal) pair is measured with ``mujoco.mj_geomDistance`` on a freshly compiled model,
not with the scene's contact-margin code path that planned and verified it.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import joint_samples, obstacle_distances

from latentcgan.cli import main
from latentcgan.world.regions import sample_region_postures
from latentcgan.world.scene import Condition, Scene

CONDITION = Condition(0.65, 0.0, 0.55)


def _fmt(q) -> str:
    return ",".join(repr(float(v)) for v in q)


@pytest.fixture(scope="module")
def query():
    scene = Scene(CONDITION)
    return sample_region_postures(scene, ["bottom", "upper"], np.random.default_rng(0))


@pytest.mark.parametrize("margin", [0.01, 0.02])
def test_every_written_sample_keeps_the_margin(query, margin, tmp_path, capsys):
    out = tmp_path / "t.mcap"
    start, goal = query
    args = ["plan", "--condition", "0.65,0,0.55", "--planner", "rrtconnect", "--out", str(out)]
    args += [f"--start={_fmt(start)}", f"--goal={_fmt(goal)}", "--clearance", str(margin)]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert f"margin {margin * 100:g} cm" in printed
    samples, meta = joint_samples(out.read_bytes())
    assert float(meta["clearance_margin_m"]) == margin
    assert len(samples) > 500 and np.allclose(samples[0], start) and np.allclose(samples[-1], goal)
    dist = obstacle_distances(CONDITION, samples)
    assert dist.min() >= margin - 1e-6, dist.min()


def test_without_the_margin_the_same_query_grazes_the_shelf(query, tmp_path, capsys):
    """The query above is one where the margin matters (so the test above can fail)."""
    out = tmp_path / "t.mcap"
    start, goal = query
    args = ["plan", "--condition", "0.65,0,0.55", "--planner", "rrtconnect", "--out", str(out)]
    args += [f"--start={_fmt(start)}", f"--goal={_fmt(goal)}", "--clearance", "0"]
    assert main(args) == 0
    samples, _ = joint_samples(out.read_bytes())
    assert 0.0 <= obstacle_distances(CONDITION, samples).min() < 0.01


def test_no_path_keeping_the_margin_within_the_cap_is_exit_1_and_no_file(query, tmp_path, capsys):
    out = tmp_path / "t.mcap"
    start, goal = query
    args = ["plan", "--condition", "0.65,0,0.55", "--planner", "rrtconnect", "--out", str(out)]
    args += [f"--start={_fmt(start)}", f"--goal={_fmt(goal)}", "--clearance", "0.05"]
    assert main([*args, "--timeout", "0.001"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error:") and "no path" in err
    assert not out.exists() and not list(tmp_path.iterdir())


def test_the_clearance_view_agrees_with_exact_distances():
    """Scene.with_clearance(m).collides == collision or obstacle distance < m (Scene.check)."""
    scene = Scene(CONDITION)
    view = scene.with_clearance(0.01)
    rng = np.random.default_rng(0)
    from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER

    thetas = rng.uniform(JOINT_LOWER, JOINT_UPPER, size=(3000, 6))
    for condition in (CONDITION, Condition(0.8, 0.2, 0.7)):
        scene.set_condition(condition)  # the view follows the scene's condition
        r = scene.check(thetas)
        near = np.minimum(r.clearance, r.env_clearance) < 0.01
        assert np.array_equal(view.collides(thetas), r.collision | near)
        assert (near & ~r.collision).sum() > 10  # postures the margin alone refuses
        assert view.condition == condition and scene.with_clearance(0.01) is view
    assert np.array_equal(scene.with_clearance(0.0).collides(thetas), scene.collides(thetas))
