# Every command runs under pipeline/python.sh: the project's interpreter (.venv/bin/python of
# the checkout, however dvc was started: `.venv/bin/dvc repro`, an activated venv, make) with
# this copy's own src/ on PYTHONPATH, not the package from wherever it was pip-installed: DVC
# experiments and `make repro PROFILE=...` run in copies of the repository and must run their
# own code.
stages:
  conditions:
    cmd: sh pipeline/python.sh pipeline/conditions.py
    deps:
      - pipeline/conditions.py
      - src/latentcgan/world/scene.py
      - src/latentcgan/world/conditions.py
    params:
      - scene
    outs:
      - data/conditions.npz
  collect:
    cmd: sh pipeline/python.sh pipeline/collect.py
    deps:
      - pipeline/collect.py
      - src/latentcgan/world/scene.py
      - src/latentcgan/world/conditions.py
      - src/latentcgan/world/dataset.py
    params:
      - collect
    outs:
      - data/dataset
    metrics:
      - metrics/collect.json:
          cache: false
      - metrics/timings/collect.json:
          cache: false
  train:
    # One stage per variant (the key). The paper's three read neither the path-distillation
    # targets nor the extension variants' params (their weights do not depend on them:
    # tests/learning/test_hard_negatives.py), so each variant lists only its own: an experiment
    # on flow_pathdistill's params or targets leaves train@full/no_map/no_col up to date.
    # (`targets` and `variant_params` of the paper's three repeat a dep / params key they have.)
    foreach:
      full: {targets: data/dataset, variant_params: train}
      no_map: {targets: data/dataset, variant_params: train}
      no_col: {targets: data/dataset, variant_params: train}
      flow_pathdistill:
        targets: data/path_targets.npz
        variant_params: variants.flow_pathdistill
    do:
      cmd: sh pipeline/python.sh pipeline/train.py ${key}
      deps:
        - pipeline/python.sh
        - pipeline/train.py
        - src/latentcgan/learning/train.py
        - src/latentcgan/learning/hard_negatives.py
        - src/latentcgan/learning/distributed.py
        - src/latentcgan/hardware.py
        - src/latentcgan/learning/models.py
        - src/latentcgan/learning/losses.py
        - src/latentcgan/learning/quality.py
        # train.select_metric: candidates scores snapshots with the planner's candidate pass
        # (motion/selection.py); the planner modules it runs are not listed, so that planner
        # edits do not rerun the four trainings, whose bytes they cannot change while the
        # selection is off (the default)
        - src/latentcgan/motion/selection.py
        - src/latentcgan/world/regions.py
        - src/latentcgan/world/scene.py
        - src/latentcgan/world/conditions.py
        - src/latentcgan/world/dataset.py
        - data/dataset
        - data/conditions.npz
        - ${item.targets}
      params:
        - model
        - train
        - ${item.variant_params}
      outs:
        # committed to git (cache: false, < 1 MB each), so a fresh clone can plan at once;
        # persist: DVC does not delete the shipped weights before the run, so a failing
        # training leaves them in place (train writes model.pt atomically when it is done)
        - models/${key}/model.pt:
            cache: false
            persist: true
        # persist: an interrupted run resumes (checkpoints/) and its DVCLive curves continue;
        # committed to git (cache: false, ~0.3 MB each) like the weights, so that a fresh
        # clone's `make repro` finds the trainings up to date instead of retraining all four
        - logs/train/${key}:
            cache: false
            persist: true
      metrics:
        # persist too: the shipped model's figures stay beside it when a run fails
        - metrics/train/${key}.json:
            cache: false
            persist: true
        - metrics/timings/train/${key}.json:
            cache: false
            persist: true
  queries:
    cmd: sh pipeline/python.sh pipeline/queries.py
    deps:
      - pipeline/queries.py
      - src/latentcgan/world/queries.py
      - src/latentcgan/world/regions.py
      - src/latentcgan/world/scene.py
      - src/latentcgan/world/conditions.py
    params:
      - queries
    outs:
      - data/queries.npz
    metrics:
      - metrics/queries.json:
          cache: false
      - metrics/timings/queries.json:
          cache: false
  path_targets:
    # Issue 11, path distillation: targets for train.lambda_path (unused while it is 0).
    cmd: sh pipeline/python.sh pipeline/path_targets.py
    deps:
      - pipeline/path_targets.py
      - src/latentcgan/planning/bezier.py
      - src/latentcgan/world/queries.py
      - src/latentcgan/world/regions.py
      - src/latentcgan/world/scene.py
      - src/latentcgan/world/conditions.py
    params:
      - path_targets
    outs:
      - data/path_targets.npz
    metrics:
      - metrics/path_targets.json:
          cache: false
  evaluate:
    foreach: [full, no_map, no_col, flow_pathdistill]
    do:
      cmd: sh pipeline/python.sh pipeline/evaluate.py ${item}
      deps:
        - pipeline/python.sh
        - pipeline/evaluate.py
        - src/latentcgan/experiments/evaluation.py
        - src/latentcgan/recording/episodes.py
        - src/latentcgan/recording/episode_recordings.py
        - src/latentcgan/recording/rerun_recordings.py
        - src/latentcgan/world/regions.py
        - src/latentcgan/world/queries.py
        - src/latentcgan/learning/models.py
        - src/latentcgan/world/scene.py
        - src/latentcgan/world/conditions.py
        - data/queries.npz
        - data/conditions.npz
        - models/${item}/model.pt
      params:
        - evaluate
      outs:
        - logs/episodes/evaluate_${item}.mcap:
            cache: false
        # also writes logs/rerun/evaluate_${item}/*.rrd, deliberately not an output: rerun-sdk
        # 0.41 puts clock-based ids in every .rrd, so their hashes would change dvc.lock on
        # every rerun (`dvc repro -f evaluate` rewrites them)
      metrics:
        - metrics/evaluate/${item}.json:
            cache: false
        - metrics/timings/evaluate/${item}.json:
            cache: false
  curves:
    # Issue 11: Table 1's K columns, the first free of the line and K - 1 latent Bezier curves
    foreach: [full, no_map, no_col, flow_pathdistill]
    do:
      cmd: sh pipeline/python.sh pipeline/curves.py ${item}
      deps:
        - pipeline/python.sh
        - pipeline/curves.py
        - src/latentcgan/experiments/curves.py
        - src/latentcgan/experiments/evaluation.py
        - src/latentcgan/planning/bezier.py
        - src/latentcgan/planning/latent.py
        - src/latentcgan/learning/models.py
        - src/latentcgan/world/queries.py
        - src/latentcgan/world/scene.py
        - src/latentcgan/world/conditions.py
        - data/queries.npz
        - data/conditions.npz
        - models/${item}/model.pt
      params:
        - curves
        - evaluate.success_threshold
        - evaluate.dense_max_step
      metrics:
        - metrics/curves/${item}.json:
            cache: false
        - metrics/timings/curves/${item}.json:
            cache: false
  curves_joint:
    # the same in the scaled joint space (G = E = identity): no model
    cmd: sh pipeline/python.sh pipeline/curves.py joint_space
    deps:
      - pipeline/python.sh
      - pipeline/curves.py
      - src/latentcgan/experiments/curves.py
      - src/latentcgan/experiments/evaluation.py
      - src/latentcgan/planning/bezier.py
      - src/latentcgan/planning/latent.py
      - src/latentcgan/world/queries.py
      - src/latentcgan/world/scene.py
      - src/latentcgan/world/conditions.py
      - data/queries.npz
      - data/conditions.npz
    params:
      - curves
      - evaluate.success_threshold
      - evaluate.dense_max_step
    metrics:
      - metrics/curves/joint_space.json:
          cache: false
      - metrics/timings/curves/joint_space.json:
          cache: false
  table1:
    cmd: sh pipeline/python.sh pipeline/table1.py
    deps:
      - pipeline/table1.py
      - src/latentcgan/experiments/evaluation.py
      # every variant's file (the extensions' too), as pipeline/table1.py reads them all
      - metrics/evaluate
      - metrics/curves
    outs:
      - reports/table1.md:
          cache: false
  optimize:
    cmd: sh pipeline/python.sh pipeline/optimize.py
    deps:
      - pipeline/python.sh
      - pipeline/optimize.py
      - src/latentcgan/experiments/stage_inputs.py
      - src/latentcgan/hardware.py
      - src/latentcgan/experiments/optimization.py
      - src/latentcgan/planning/latent.py
      - src/latentcgan/planning/path_optimizer.py
      - src/latentcgan/planning/repair.py
      - src/latentcgan/recording/episodes.py
      - src/latentcgan/learning/models.py
      - src/latentcgan/world/queries.py
      - src/latentcgan/world/scene.py
      - data/queries.npz
      - data/conditions.npz
      - models/${plan.variant}/model.pt
    params:
      - optimize
      - plan.variant
    outs:
      - reports/table2.md:
          cache: false
      - reports/figures/optimize_profiles.png:
          cache: false
      - logs/episodes/optimize.mcap:
          cache: false
    metrics:
      - metrics/optimize.json:
          cache: false
      - metrics/timings/optimize.json:
          cache: false
    plots:
      - plots/optimize/convergence.json:
          cache: false
          x: iteration
          y: relative_cost
          template: lines_by_objective  # .dvc/plots/: a line per objective, log y
  timing:
    # Wall-clock timings: metrics/timing.json records the machine; rerun with
    # `dvc repro -f timing` (or --no-run-cache) to measure afresh instead of restoring.
    cmd: sh pipeline/python.sh pipeline/timing.py
    deps:
      - pipeline/python.sh
      - pipeline/timing.py
      - src/latentcgan/experiments/stage_inputs.py
      - src/latentcgan/hardware.py
      - src/latentcgan/experiments/timing_race.py
      - src/latentcgan/motion/planner.py
      - src/latentcgan/motion/trajectory.py
      - src/latentcgan/planning/latent.py
      - src/latentcgan/planning/path_optimizer.py
      - src/latentcgan/planning/repair.py
      - src/latentcgan/planning/flow_kernel.py
      - src/latentcgan/planning/smoothing.py
      - src/latentcgan/recording/episodes.py
      - src/latentcgan/learning/models.py
      - src/latentcgan/world/queries.py
      - src/latentcgan/world/scene.py
      - data/queries.npz
      - data/conditions.npz
      - models/${plan.variant}/model.pt
    params:
      - timing
      - trajectory
      - plan.variant
      - plan.dense_candidates
      - plan.shorten
      - plan.shorten_budget_s
      - plan.repair
      - plan.repair_max_stretches
      - plan.repair_max_span
      - plan.repair_budget_s
    outs:
      - reports/table3.md:
          cache: false
      - reports/figures/timing_growth.png:
          cache: false
      - logs/episodes/timing.mcap:
          cache: false
    metrics:
      - metrics/timing.json:
          cache: false
    plots:
      - plots/timing/growth.json:
          cache: false
          x: difficulty_checks
          y: time_ms
          template: points_by_method  # .dvc/plots/: a colour per method, log y
  export:
    # Sample trajectories (src/latentcgan/experiments/sample_exports.py): every test query of the first
    # export.conditions test conditions, straight latent line and optimised, CAG, TOPP-RA.
    cmd: sh pipeline/python.sh pipeline/export.py
    deps:
      - pipeline/python.sh
      - pipeline/export.py
      - src/latentcgan/experiments/sample_exports.py
      - src/latentcgan/motion/solve.py
      - src/latentcgan/motion/planner.py
      - src/latentcgan/motion/trajectory.py
      - src/latentcgan/recording/trajectory_mcap.py
      - src/latentcgan/recording/rerun_recordings.py
      - src/latentcgan/recording/solution_files.py
      - src/latentcgan/planning/latent.py
      - src/latentcgan/planning/path_optimizer.py
      - src/latentcgan/planning/repair.py
      - src/latentcgan/planning/flow_kernel.py
      - src/latentcgan/planning/smoothing.py
      - src/latentcgan/learning/models.py
      - src/latentcgan/world/queries.py
      - src/latentcgan/world/scene.py
      - data/queries.npz
      - data/conditions.npz
      - models/${plan.variant}/model.pt
    params:
      - trajectory
      - plan
      - export
    outs:
      - exports
      # also writes logs/rerun/export/*.rrd (not an output: see evaluate)
    metrics:
      - metrics/export.json:
          cache: false
      - metrics/timings/export.json:
          cache: false
  report:
    cmd: sh pipeline/python.sh pipeline/report.py
    deps:
      - pipeline/report.py
      - src/latentcgan/experiments/report.py
      - src/latentcgan/world/render.py
      - src/latentcgan/world/scene.py
      - src/latentcgan/experiments/evaluation.py
      - src/latentcgan/experiments/optimization.py
      - src/latentcgan/experiments/timing_race.py
      - metrics/collect.json
      - metrics/train
      - metrics/evaluate
      - metrics/curves
      - metrics/optimize.json
      - metrics/timing.json
      - metrics/export.json
      - metrics/timings
      - logs/train
      - exports
    params:
      - optimize
      - timing
    outs:
      - reports/REPORT.md:
          cache: false
      - reports/timings.md:
          cache: false
      - reports/figures/scene.png:
          cache: false
      - reports/figures/training.png:
          cache: false
      - reports/figures/table1_success.png:
          cache: false
      - reports/figures/table2_changes.png:
          cache: false
      - reports/figures/table3_times.png:
          cache: false
      - reports/figures/trajectory.png:
          cache: false
plots:
  # the validation curves of the three variants overlaid, one plot per quality metric
  - variants_generated_colliding:
      title: "(a) G(z, c) colliding, per variant"
      x: step
      y:
        logs/train/full/plots/metrics/eval/a/generated_any.tsv: generated_any
        logs/train/no_map/plots/metrics/eval/a/generated_any.tsv: generated_any
        logs/train/no_col/plots/metrics/eval/a/generated_any.tsv: generated_any
  - variants_flange_error:
      title: "(b) flange reconstruction, median cm, per variant"
      x: step
      y:
        logs/train/full/plots/metrics/eval/b/median_cm.tsv: median_cm
        logs/train/no_map/plots/metrics/eval/b/median_cm.tsv: median_cm
        logs/train/no_col/plots/metrics/eval/b/median_cm.tsv: median_cm
  - variants_line_success:
      title: "(c) straight-line success, per variant"
      x: step
      y:
        logs/train/full/plots/metrics/eval/c/success.tsv: success
        logs/train/no_map/plots/metrics/eval/c/success.tsv: success
        logs/train/no_col/plots/metrics/eval/c/success.tsv: success
  - variants_line_colliding:
      title: "(d) colliding fraction along the lines, per variant"
      x: step
      y:
        logs/train/full/plots/metrics/eval/d/line_colliding_fraction.tsv: line_colliding_fraction
        logs/train/no_map/plots/metrics/eval/d/line_colliding_fraction.tsv: line_colliding_fraction
        logs/train/no_col/plots/metrics/eval/d/line_colliding_fraction.tsv: line_colliding_fraction
  # every DVCLive curve of each variant, one plot per file
  - logs/train/full/plots/metrics:
      x: step
  - logs/train/no_map/plots/metrics:
      x: step
  - logs/train/no_col/plots/metrics:
      x: step
