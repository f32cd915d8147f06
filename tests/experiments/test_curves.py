"""Issue 11: success with K candidate curves (Table 1's K columns, the joint-space baseline)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import yaml
from conftest import REPO, left_right_queries

from latentcgan.config import CurvesParams, EvaluateParams
from latentcgan.experiments.curves import (
    JointSpace,
    QueryCurves,
    candidate_paths,
    evaluate_curves,
    first_free,
    summarize_curves,
)
from latentcgan.experiments.evaluation import evaluate_model, table1_markdown
from latentcgan.planning.bezier import free_curves, quadratic_bezier
from latentcgan.planning.latent import candidate_controls
from latentcgan.world.queries import Queries
from latentcgan.world.scene import (
    JOINT_LOWER,
    JOINT_UPPER,
    Condition,
    scale_joints,
    unscale_joints,
)

NOMINAL = Condition(0.65, 0.0, 0.55)
DEPTH = np.zeros((495, 60, 80), dtype=np.float32)
FLOOR = np.array([0.0, 1.5, 0.0, 0.0, 0.0, 0.0])  # upper arm pointing down: in the floor


@pytest.fixture
def nominal(scene):
    scene.set_condition(NOMINAL)
    yield scene
    scene.set_condition(NOMINAL)


def _queries(scene, n: int, seed: int = 0) -> Queries:
    """n test queries with free random start and goal postures at the nominal shelf, three per
    (fake) grid condition."""
    rng = np.random.default_rng(seed)
    starts, goals = [], []
    while len(starts) < n:
        a, b = rng.uniform(JOINT_LOWER, JOINT_UPPER, (2, 6))
        if not scene.collides(np.stack([a, b])).any():
            starts.append(a)
            goals.append(b)
    return left_right_queries(starts, goals, np.arange(n) // 3, NOMINAL.as_array())


def test_first_free_finds_the_lowest_free_candidate_past_fine_and_coarse_collisions(nominal):
    rng = np.random.default_rng(0)
    free = None
    while free is None:  # a free latent path (the identity: a free joint-space line)
        a, b = rng.uniform(JOINT_LOWER, JOINT_UPPER, (2, 6))
        line = np.linspace(scale_joints(a), scale_joints(b), 40)
        free = None if nominal.collides(unscale_joints(line)).any() else line
    assert nominal.collides(FLOOR)[0]
    latent = np.repeat(free[None], 6, axis=0)  # (6, 40, 6)
    latent[0, 20] = scale_joints(FLOOR)  # a coarse waypoint (every 10th)
    latent[1, 23] = scale_joints(FLOOR)  # a fine one: only the second pass sees it
    latent[2, 39] = scale_joints(FLOOR)  # the last waypoint is coarse too
    for chunk in (1, 2, 16):
        found = first_free(JointSpace(), nominal, DEPTH[0], latent, chunk)
        assert found.index == 3, chunk
        np.testing.assert_allclose(found.ends, unscale_joints(free[[0, -1]]), atol=1e-12)
    # a free line is index 0, and only its waypoints are checked
    found = first_free(JointSpace(), nominal, DEPTH[0], latent[3:], chunk=16)
    assert found.index == 0 and found.checked == 3 * 5 + 35  # 3 candidates x 5 coarse, then 35
    # nothing free: None, every waypoint of the fine-colliding one decoded
    found = first_free(JointSpace(), nominal, DEPTH[0], latent[:3], chunk=2)
    assert found.index is None and found.decoded == 3 * 5 + 35


def test_candidates_share_exact_ends_and_candidate_zero_is_the_line():
    controls = candidate_controls(16, seed=0)
    z_s, z_g = np.full(6, 0.2), np.full(6, 0.7)
    paths = candidate_paths(z_s, z_g, controls, 50)
    assert paths.shape == (16, 50, 6)
    assert (paths[:, 0] == z_s).all() and (paths[:, -1] == z_g).all()
    np.testing.assert_allclose(paths[0], np.linspace(z_s, z_g, 50), atol=1e-15)
    # nested: the first 16 of 64 control points are the 16
    np.testing.assert_array_equal(candidate_controls(64, 0)[:15], controls)
    assert not np.allclose(paths[1], paths[0])


def test_success_at_k_follows_the_first_free_index_and_the_reconstruction():
    def result(q, first, error=0.0):
        return QueryCurves(q, 0, first, error, 0.0, 1, 1)

    results = [result(0, 0), result(1, 5), result(2, 20), result(3, None), result(4, 3, 0.06)]
    m = summarize_curves(results, (16, 64), threshold=0.05, steps=200)
    at = {k: (v["success"], v["collision_free"]) for k, v in m["at_k"].items()}
    assert at == {"1": (1, 1), "16": (2, 3), "64": (3, 4)}
    assert m["at_k"]["64"]["success_pct"] == 60.0 and m["reached"] == 4
    assert m["per_query"]["first_free"] == [0, 5, 20, None, 3]
    assert (m["first_free_line"], m["first_free_curve"], m["first_free_none"]) == (1, 3, 1)
    assert m["work"]["worst_case_postures_per_query"] == 64 * 200


def test_joint_space_curves_match_bezier_free_curves(nominal):
    queries = _queries(nominal, 12)
    params = CurvesParams(candidates=(4, 16), steps=50, chunk=4)
    m = evaluate_curves(JointSpace(), queries, DEPTH, params, 0.05, nominal)
    curves = unscale_joints(candidate_controls(16, params.seed))  # cube -> joint ranges
    expected = []
    for q in range(len(queries)):
        s, g = queries.start[q], queries.goal[q]
        # the straight line first (a control at the midpoint, as bezier.shortest_free_curve has it)
        controls = np.vstack([0.5 * (s + g), curves])
        free = free_curves(nominal, quadratic_bezier(s, controls, g, params.steps))
        expected.append(int(np.argmax(free)) if free.any() else None)
    assert m["per_query"]["first_free"] == expected
    # the check is not vacuous: lines, curves and failures all occur
    assert {0, None} <= set(expected) and any(f not in (0, None) for f in expected)
    assert m["reached"] == 12  # exact ends
    free = [sum(f is not None and f < k for f in expected) for k in (1, 4, 16)]
    assert [m["at_k"][k]["success"] for k in ("1", "4", "16")] == free


def test_k1_is_the_straight_line_evaluation(nominal):
    queries = _queries(nominal, 12)
    m = evaluate_curves(JointSpace(), queries, DEPTH, CurvesParams(steps=50), 0.05, nominal)
    params = EvaluateParams(steps=50, wrong_condition=False)
    line, episodes, _ = evaluate_model(JointSpace(), queries, DEPTH, params, nominal)
    assert [f == 0 for f in m["per_query"]["first_free"]] == [e.collision_free for e in episodes]
    test = line["splits"]["test"]
    assert m["at_k"]["1"]["success_pct"] == test["success_pct"]
    assert 0 < test["collision_free"] < 12


def _curves_metrics(n, at):
    return {
        "n": n,
        "at_k": {k: {"success_pct": s, "collision_free_pct": f} for k, (s, f) in at.items()},
        "params": {"seed": 0, "steps": 200},
        "work": {"postures_decoded_per_query_mean": 10.0, "worst_case_postures_per_query": 12800},
    }


def test_table1_gets_k_columns_and_the_joint_space_row_and_renders_without_them():
    split = {"n": 3, "success_pct": 33.3, "collision_free_pct": 66.7}
    metrics = {"full": {"splits": {"train": split, "test": split}}}
    details = {
        "reached_pct": 50.0,
        "reconstruction_error_median_m": 0.02,
        "dense_free_of_success": 1,
        "success": 1,
        "paths_with_self_collision": 0,
        "paths_with_env_collision": 0,
        "paths_with_shelf_collision": 1,
    }
    metrics["full"]["splits"]["test"] = {**split, **details}
    curves = {
        "full": _curves_metrics(3, {"1": (33.3, 66.7), "16": (66.7, 66.7), "64": (100.0, 100.0)}),
        "joint_space": _curves_metrics(
            3, {"1": (0.0, 0.0), "16": (33.3, 33.3), "64": (66.7, 66.7)}
        ),
    }
    text = table1_markdown(metrics, curves)
    assert "| Test (ours) | Test (paper) | Test K = 16 | Test K = 64 | Held-out (ours) |" in text
    assert "| full | 33.3 (66.7) | 72.7 (85.3) | 33.3 (66.7) | 70.9 (89.4) | 66.7 (66.7) | " in text
    assert "| 100.0 (100.0) | – |" in text
    row = "| joint space (G = E = identity) | – | – | 0.0 (0.0) | – | 33.3 (33.3) | 66.7 (66.7) |"
    assert row + " – |" in text
    assert "K − 1 quadratic Bézier curves" in text and "seed 0" in text
    # without the curves metrics: the table as before, no K columns, no joint-space row
    plain = table1_markdown(metrics)
    assert "| Test (ours) | Test (paper) | Held-out (ours) |" in plain
    assert "Test K" not in plain and "joint space" not in plain
    assert "| full | 33.3 (66.7) | 72.7 (85.3) | 33.3 (66.7) | 70.9 (89.4) | – |" in plain


def _stage(cwd, *args):
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    return subprocess.run(
        [sys.executable, str(REPO / "pipeline/curves.py"), *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_stage_rejects_an_unknown_variant_and_bad_params_and_writes_nothing(tmp_path):
    shutil.copy(REPO / "params.yaml", tmp_path / "params.yaml")
    (tmp_path / "models/full").mkdir(parents=True)
    (tmp_path / "models/full/model.pt").write_bytes(b"")
    proc = _stage(tmp_path, "nonsense")
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("error: variant 'nonsense': expected joint_space or a trained")
    assert "(full)" in proc.stderr and "Traceback" not in proc.stderr
    params = yaml.safe_load((tmp_path / "params.yaml").read_text())
    params["curves"]["candidates"] = [16, 0]
    (tmp_path / "params.yaml").write_text(json.dumps(params))
    proc = _stage(tmp_path, "joint_space")
    assert proc.returncode == 2
    assert "curves.candidates" in proc.stderr and "[16, 0]" in proc.stderr
    assert not (tmp_path / "metrics").exists()
    help_ = _stage(tmp_path, "--help")
    assert help_.returncode == 0 and "joint_space" in help_.stdout


def test_the_dense_search_goes_past_a_candidate_that_tunnels_between_its_postures(nominal):
    rng = np.random.default_rng(1)
    tunnel = line = None
    while tunnel is None or line is None:  # 3-posture paths, free at their postures
        a, b = rng.uniform(JOINT_LOWER, JOINT_UPPER, (2, 6))
        path = np.linspace(scale_joints(a), scale_joints(b), 3)
        if nominal.collides(unscale_joints(path)).any():
            continue
        if nominal.path_is_free(unscale_joints(path), 0.01):
            line = path if line is None else line
        else:
            tunnel = path if tunnel is None else tunnel
    latent = np.stack([tunnel, line])
    found = first_free(JointSpace(), nominal, DEPTH[0], latent, chunk=2)
    assert found.index == 0 and found.dense_index is None  # the paper's rule takes the tunnel
    found = first_free(JointSpace(), nominal, DEPTH[0], latent, chunk=2, dense_step=0.01)
    assert found.index == 0 and found.dense_index == 1


def test_dense_success_at_k_needs_the_dense_index_and_the_reconstruction():
    def result(first, dense, error=0.0):
        return QueryCurves(0, 0, first, error, 0.0, 1, 1, dense)

    results = [result(0, 0), result(0, 5), result(2, None), result(1, 1, 0.06)]
    m = summarize_curves(results, (4, 16), threshold=0.05, steps=50, dense=True)
    assert [m["at_k"][k]["dense_success"] for k in ("1", "4", "16")] == [1, 1, 2]
    assert [m["at_k"][k]["success"] for k in ("1", "4", "16")] == [2, 3, 3]
    assert m["per_query"]["first_dense_free"] == [0, 5, None, 1]
    assert "dense_success" not in summarize_curves(results, (4,), 0.05, 50)["at_k"]["4"]
