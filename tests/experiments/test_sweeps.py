"""The experiment registry (latentcgan.experiments.sweeps): rows from `dvc exp show --json`,
rows from the workspace's own run, notes kept on merge, the scaling figure's curves."""

import json
import shutil
from pathlib import Path

import pytest

from latentcgan.errors import InputError
from latentcgan.experiments import sweeps as S

ROOT = Path(__file__).resolve().parents[2]
TRAIN = {"steps": 3000, "quality_test": {"a/generated_any": 0.01, "b/median_cm": 0.0,
         "b/under_5cm": 1.0, "c/success": 0.25, "d/line_colliding_fraction": 0.2}}  # fmt: skip
TIMES = {"seconds": 600.0, "steps_per_second": 5.0}
EVALUATE = {"splits": {"test": {"success_pct": 21.0, "collision_free_pct": 22.0,
                                "reached_pct": 95.0},
                       "train": {"success_pct": 30.0}, "unused": {"success_pct": 19.0}},
            "wrong_condition": {"drop_points": -4.5}}  # fmt: skip
CURVES = {"at_k": {"1": {"dense_success_pct": 21.0}, "16": {"dense_success_pct": 66.0}}}


def _exp_show():
    def files(params, metrics):
        return {"params": {"params.yaml": {"data": params}},
                "metrics": {k: {"data": v} for k, v in metrics.items()}}  # fmt: skip

    base = {"train": {"steps": 6000, "threads": 1}, "model": {"kind": "mlp"}}
    exp = {"train": {"steps": 3000, "threads": 2}, "model": {"kind": "flow"}}
    metrics = {S.TRAIN: TRAIN, S.TRAIN_TIMES: TIMES, S.EVALUATE: EVALUATE}
    return [
        {
            "rev": "b" * 40,
            "data": files(base, {}),
            "experiments": [
                {"revs": [{"rev": "e" * 40, "name": "short", "data": files(exp, metrics)}]},
                {"revs": [{"rev": "f" * 40, "name": "failed", "data": files(exp, {})}]},
                {  # a running experiment: dvc shows the baseline's metrics in its workspace
                    "revs": [{"rev": "a" * 40, "name": "running", "data": files(exp, metrics)}],
                    "executor": {"state": "running", "name": "tempdir", "local": None},
                },
            ],
        }
    ]


def test_rows_from_exp_show_have_the_params_diff_and_the_figures():
    (row,) = S.parse_exp_show(_exp_show())  # the failed (no metrics) and running are skipped
    assert row["name"] == "short" and row["baseline"] == "b" * 40 and row["source"] == "dvc exp"
    assert row["params"] == {"model.kind": "flow", "train.steps": 3000}  # threads ignored
    assert row["minutes"] == 10.0 and row["steps_per_second"] == 5.0
    assert row["c_success_pct"] == 25.0 and row["test_success_pct"] == 21.0
    assert row["train_success_pct"] == 30.0 and row["heldout_success_pct"] == 19.0
    assert row["wrong_condition_drop"] == 4.5  # in points: 21 -> 16.5 with the wrong image
    assert row["k16_dense_pct"] is None  # the experiment did not run curves@full


def test_the_k16_column_is_the_experiments_own_curves_not_its_baselines():
    entries = _exp_show()
    base_curves = {"at_k": {"16": {"dense_success_pct": 80.0}}}
    entries[0]["data"]["metrics"][S.CURVES] = {"data": base_curves}
    exp = entries[0]["experiments"][0]["revs"][0]["data"]["metrics"]
    exp[S.CURVES] = {"data": base_curves}  # an older row: the baseline's file carried along
    (row,) = S.parse_exp_show(entries)
    assert row["k16_dense_pct"] is None
    exp[S.CURVES] = {"data": CURVES}  # curves@full rerun on the experiment's model
    (row,) = S.parse_exp_show(entries)
    assert row["k16_dense_pct"] == 66.0
    text = S.render([row], None)
    assert "| 30.0 / 19.0 · 4.5 · 66.0 |" in text


def test_an_experiment_of_the_flow_variant_reads_its_own_metrics_files():
    """`make experiment VARIANT=flow_pathdistill`: full's files are the baseline's, the flow's
    changed; the row takes the flow's figures and names the variant."""

    def files(params, metrics):
        return {"params": {"params.yaml": {"data": params}},
                "metrics": {k: {"data": v} for k, v in metrics.items()}}  # fmt: skip

    flow_train = {**TRAIN, "steps": 6000}
    flow = S.variant_files("flow_pathdistill")
    old_flow = {flow[0]: {**TRAIN, "steps": 1}, flow[1]: TIMES, flow[2]: EVALUATE}
    assert flow[3] == "metrics/curves/flow_pathdistill.json"
    full = {S.TRAIN: TRAIN, S.TRAIN_TIMES: TIMES, S.EVALUATE: EVALUATE}
    new_eval = {"splits": {"test": {"success_pct": 55.0}}}
    base = {"path_targets": {"candidates": 64}}
    exp = {"path_targets": {"candidates": 256}}
    entries = [{
        "rev": "b" * 40,
        "data": files(base, {**full, **old_flow}),
        "experiments": [{"revs": [{
            "rev": "e" * 40, "name": "cand256",
            "data": files(exp, {**full, flow[0]: flow_train, flow[1]: TIMES, flow[2]: new_eval}),
        }]}],
    }]  # fmt: skip
    (row,) = S.parse_exp_show(entries)
    assert row["variant"] == "flow_pathdistill" and row["steps"] == 6000
    assert row["test_success_pct"] == 55.0 and row["params"] == {"path_targets.candidates": 256}


def test_merge_replaces_a_rerun_and_keeps_its_hand_written_note():
    (row,) = S.parse_exp_show(_exp_show())
    registry = [{**row, "test_success_pct": 1.0, "note": "hypothesis and verdict"}]
    (merged,) = S.merge(registry, [row])
    assert merged["test_success_pct"] == 21.0 and merged["note"] == "hypothesis and verdict"


def test_the_default_run_row_reads_the_workspace_metrics(tmp_path, monkeypatch):
    shutil.copy(ROOT / "params.yaml", tmp_path / "params.yaml")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match="missing metrics/train/flow_pathdistill.json"):
        S.default_run_row("flow_pathdistill", "default", "c" * 40)
    for path, data in (("metrics/train", TRAIN), ("metrics/timings/train", TIMES),
                       ("metrics/evaluate", EVALUATE)):  # fmt: skip
        (tmp_path / path).mkdir(parents=True)
        (tmp_path / path / "flow_pathdistill.json").write_text(json.dumps(data))
    row = S.default_run_row("flow_pathdistill", "default", "c" * 40)
    assert row["k16_dense_pct"] is None  # no curves metrics: the column stays empty
    (tmp_path / "metrics/curves").mkdir(parents=True)
    (tmp_path / "metrics/curves/flow_pathdistill.json").write_text(json.dumps(CURVES))
    row = S.default_run_row("flow_pathdistill", "default", "c" * 40)
    assert row["k16_dense_pct"] == 66.0
    assert row["rev"] == "default-run:flow_pathdistill:" + "c" * 40
    assert row["params"]["model.kind"] == "flow" and row["params"]["train.lambda_rec"] == 0.0
    assert row["source"] == "make repro" and row["test_success_pct"] == 21.0


def test_rows_with_a_curve_label_make_their_own_scaling_curve(tmp_path):
    (row,) = S.parse_exp_show(_exp_show())
    longer = {**row, "rev": "x", "name": "long", "steps": 12000, "minutes": 40.0}
    rows = [{**row, "curve": "flow"}, {**longer, "curve": "flow"}, {**row, "rev": "y"}]
    points = S.curve_points(rows)
    assert list(points) == ["flow"] and [p[0] for p in points["flow"]] == [3000, 12000]
    text = S.render(rows, None)
    assert "flow: short (3000 steps); flow: long (12000 steps)" in text
    assert S.plot_scaling(rows, tmp_path / "scaling.png").is_file()


def test_cache_gaps_name_the_outputs_an_experiment_could_not_commit():
    status_all = {
        "train@full": [{"changed outs": {"logs/train/full": "not in cache"}}],
        "train@no_map": [{"changed outs": {"logs/train/no_map": "not in cache"}}],
        "evaluate@no_col": [
            {"changed deps": {"data/queries.npz": "deleted"}},
            {"changed outs": {"logs/episodes/evaluate_no_col.mcap": "deleted"}},
        ],
        "report": [{"changed deps": {"logs/train": "modified"}}],
        "curves@full": [{"changed outs": {"metrics/curves/full.json": "modified"}}],
    }
    # train@full is in evaluate@full's pipeline: the experiment reruns it
    status_target = {"train@full": status_all["train@full"]}
    assert S.cache_gaps(status_all, status_target) == [
        "train@no_map: logs/train/no_map (not in cache)",
        "evaluate@no_col: logs/episodes/evaluate_no_col.mcap (deleted)",
    ]
    assert S.cache_gaps({"report": status_all["report"]}, {}) == []


def test_check_cache_fails_with_the_missing_outputs(monkeypatch):
    class Done:
        def __init__(self, out):
            self.returncode, self.stdout, self.stderr = 0, json.dumps(out), ""

    full = {"train@no_map": [{"changed outs": {"logs/train/no_map": "not in cache"}}]}
    monkeypatch.setattr(
        S.subprocess, "run", lambda cmd, **kw: Done({} if "--with-deps" in cmd else full)
    )
    with pytest.raises(InputError, match=r"lacks 1 output.*train@no_map: logs/train/no_map"):
        S.check_cache()
    assert S.main(["--check-cache"]) == 2
    monkeypatch.setattr(S.subprocess, "run", lambda cmd, **kw: Done({}))
    S.check_cache()
    assert S.main(["--check-cache"]) == 0
