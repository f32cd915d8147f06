"""End to end at tiny size: `dvc repro` of queries, evaluate@<variant>, curves@<variant>,
curves_joint and table1 in a copy."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
from conftest import BIN, run_in
from mcap.reader import make_reader

VARIANTS = ("full", "no_map", "no_col")


def test_queries_evaluate_table1_stages(repo_copy):
    repo = repo_copy
    run_in(repo, [str(BIN / "dvc"), "repro", "conditions", "queries"])
    with np.load(repo / "data/queries.npz") as z:
        assert set(z.files) >= {"split", "condition_index", "start", "goal", "start_region"}
        assert z["start"].shape == (18, 6)  # tiny: 2 conditions x 3 queries x 3 splits
        assert sorted(set(z["split"].tolist())) == ["test", "train", "unused"]
    # tiny untrained models stand in for the train stage's checkpoints
    code = (
        "from latentcgan.learning.models import build_model, save_model\n"
        "for k, v in enumerate(['full', 'no_map', 'no_col']):\n"
        "    save_model(f'models/{v}/model.pt', build_model(seed=k))\n"
    )
    subprocess.run([sys.executable, "-c", code], cwd=repo, check=True)
    for v in VARIANTS:
        run_in(repo, [str(BIN / "dvc"), "repro", "--single-item", f"evaluate@{v}"])
    for stage in [f"curves@{v}" for v in VARIANTS] + ["curves_joint"]:
        run_in(repo, [str(BIN / "dvc"), "repro", "--single-item", stage])
    run_in(repo, [str(BIN / "dvc"), "repro", "--single-item", "table1"])
    for name in (*VARIANTS, "joint_space"):
        c = json.loads((repo / f"metrics/curves/{name}.json").read_text())
        assert c["name"] == name and c["n"] == 6 and set(c["at_k"]) == {"1", "16", "64"}
        assert len(c["per_query"]["first_free"]) == 6
        assert c["work"]["postures_decoded_per_query_max"] <= 64 * 40  # tiny: 40 steps
        assert (repo / f"metrics/timings/curves/{name}.json").is_file()
    assert c["reached"] == 6  # joint space: exact ends
    for v in VARIANTS:
        m = json.loads((repo / f"metrics/evaluate/{v}.json").read_text())
        assert m["variant"] == v and m["splits"]["test"]["n"] == 6
        assert m["wrong_condition"]["n"] == 6
        with open(repo / f"logs/episodes/evaluate_{v}.mcap", "rb") as f:
            stats = make_reader(f).get_summary().statistics
        assert stats.message_count == 4 * (18 + 6)  # 4 record types, matched + wrong
        rrds = sorted((repo / f"logs/rerun/evaluate_{v}").glob("*.rrd"))
        assert len(rrds) == 2 and all(p.stat().st_size > 10_000 for p in rrds)
    table = (repo / "reports/table1.md").read_text()
    assert "72.7 (85.3)" in table and "w/o L_col" in table
    assert "| Test K = 16 | Test K = 64 |" in table
    assert "| joint space (G = E = identity) |" in table
