stages:
  conditions:
    cmd: python pipeline/conditions.py
    deps:
      - pipeline/conditions.py
      - src/latentcgan/scene.py
      - src/latentcgan/conditions.py
    params:
      - scene
    outs:
      - data/conditions.npz
  collect:
    cmd: python pipeline/collect.py
    deps:
      - pipeline/collect.py
      - src/latentcgan/scene.py
      - src/latentcgan/conditions.py
      - src/latentcgan/dataset.py
    params:
      - collect
    outs:
      - data/dataset
    metrics:
      - metrics/collect.json:
          cache: false
  train:
    foreach: [full, no_map, no_col]
    do:
      cmd: python pipeline/train.py ${item}
      deps:
        - pipeline/train.py
        - src/latentcgan/train.py
        - src/latentcgan/models.py
        - src/latentcgan/losses.py
        - src/latentcgan/quality.py
        - src/latentcgan/regions.py
        - src/latentcgan/scene.py
        - src/latentcgan/conditions.py
        - src/latentcgan/dataset.py
        - data/dataset
        - data/conditions.npz
      params:
        - model
        - train
      outs:
        - models/${item}/model.pt
        # persist: an interrupted run resumes (checkpoints/) and its DVCLive curves continue
        - logs/train/${item}:
            persist: true
      metrics:
        - metrics/train/${item}.json:
            cache: false
  queries:
    cmd: python pipeline/queries.py
    deps:
      - pipeline/queries.py
      - src/latentcgan/queries.py
      - src/latentcgan/regions.py
      - src/latentcgan/scene.py
      - src/latentcgan/conditions.py
    params:
      - queries
    outs:
      - data/queries.npz
    metrics:
      - metrics/queries.json:
          cache: false
  evaluate:
    foreach: [full, no_map, no_col]
    do:
      cmd: python pipeline/evaluate.py ${item}
      deps:
        - pipeline/evaluate.py
        - src/latentcgan/evaluate.py
        - src/latentcgan/episodes.py
        - src/latentcgan/record_episodes.py
        - src/latentcgan/record_rerun.py
        - src/latentcgan/regions.py
        - src/latentcgan/queries.py
        - src/latentcgan/models.py
        - src/latentcgan/scene.py
        - src/latentcgan/conditions.py
        - data/queries.npz
        - data/conditions.npz
        - models/${item}/model.pt
      params:
        - evaluate
      outs:
        - logs/episodes/evaluate_${item}.mcap:
            cache: false
        - logs/rerun/evaluate_${item}:
            cache: false
      metrics:
        - metrics/evaluate/${item}.json:
            cache: false
  table1:
    cmd: python pipeline/table1.py
    deps:
      - pipeline/table1.py
      - src/latentcgan/table1.py
      - src/latentcgan/evaluate.py
      - metrics/evaluate/full.json
      - metrics/evaluate/no_map.json
      - metrics/evaluate/no_col.json
    outs:
      - reports/table1.md:
          cache: false
  optimize:
    cmd: python pipeline/optimize.py
    deps:
      - pipeline/optimize.py
      - src/latentcgan/table2.py
      - src/latentcgan/table3.py
      - src/latentcgan/planning.py
      - src/latentcgan/repair.py
      - src/latentcgan/episodes.py
      - src/latentcgan/models.py
      - src/latentcgan/queries.py
      - src/latentcgan/scene.py
      - data/queries.npz
      - data/conditions.npz
      - models/${optimize.variant}/model.pt
    params:
      - optimize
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
    plots:
      - plots/optimize/convergence.json:
          cache: false
          x: iteration
          y: relative_cost
  timing:
    # Wall-clock timings: metrics/timing.json records the machine; rerun with
    # `dvc repro -f timing` (or --no-run-cache) to measure afresh instead of restoring.
    cmd: python pipeline/timing.py
    deps:
      - pipeline/timing.py
      - src/latentcgan/table3.py
      - src/latentcgan/planning.py
      - src/latentcgan/repair.py
      - src/latentcgan/episodes.py
      - src/latentcgan/models.py
      - src/latentcgan/queries.py
      - src/latentcgan/scene.py
      - data/queries.npz
      - data/conditions.npz
      - models/${timing.variant}/model.pt
    params:
      - timing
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
  export:
    # Sample trajectories (src/latentcgan/exports.py): every test query of the first
    # export.conditions test conditions, straight latent line and optimised, CAG, TOPP-RA.
    cmd: python pipeline/export.py
    deps:
      - pipeline/export.py
      - src/latentcgan/exports.py
      - src/latentcgan/solve.py
      - src/latentcgan/trajectory.py
      - src/latentcgan/export_mcap.py
      - src/latentcgan/record_rerun.py
      - src/latentcgan/planning.py
      - src/latentcgan/repair.py
      - src/latentcgan/models.py
      - src/latentcgan/queries.py
      - src/latentcgan/scene.py
      - data/queries.npz
      - data/conditions.npz
      - models/full/model.pt
    params:
      - trajectory
      - plan
      - export
    outs:
      - exports
      - logs/rerun/export:
          cache: false
    metrics:
      - metrics/export.json:
          cache: false
  report:
    cmd: python pipeline/report.py
    deps:
      - pipeline/report.py
      - src/latentcgan/report.py
      - src/latentcgan/table1.py
      - src/latentcgan/table2.py
      - src/latentcgan/table3.py
      - metrics/collect.json
      - metrics/train
      - metrics/evaluate
      - metrics/optimize.json
      - metrics/timing.json
      - metrics/export.json
      - logs/train
      - exports
    params:
      - optimize
      - timing
    outs:
      - reports/REPORT.md:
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
  - logs/train/full/plots/metrics:
      x: step
  - logs/train/no_map/plots/metrics:
      x: step
  - logs/train/no_col/plots/metrics:
      x: step
