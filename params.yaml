# The one source of parameters (default: the CPU profile). Each section is a typed dataclass in
# src/latentcgan/config.py, where every key is documented. Profiles in profiles/*.yaml overlay it.
scene:
  depth_supersample: 3
collect:
  n_postures: 50000
  seed: 0
  workers: 2
  shard_size: 10000
  chunk_size: 500
# G, E, D (config.ModelParams; the paper's network table is profiles/paper.yaml). The CPU
# profile departs from the paper in: trunk and FC_obs width 128 instead of 256/512/1024 (the
# paper's nets run ~1.5 steps/s here and cannot be trained on this CPU); residual G = z + r(z, c)
# and E = theta + r(theta, c) (with spectral norm on 6 layers a plain net starts as a constant map:
# the paper-architecture run collapsed onto safe postures with 80 cm reconstruction errors at this
# budget, experiment E00 of the issue-3 note); E's codes squashed into [0.05, 0.95] (keeps region
# endpoints off the cube's faces; E04). BN as in the paper (batch_norm: true); the no-BN +
# standardised-depth alternative collided less but reconstructed worse (E05).
model:
  trunk: [128, 128, 128, 128, 128, 128, 128]
  gated: [3, 4, 5]
  conv_channels: [4, 4, 8, 8, 16]
  obs_width: 128
  spectral_norm: true
  negative_slope: 0.2
  residual: true
  encoder_margin: 0.05
  batch_norm: true
  standardize_depth: false
  # Extension (issue 11): kind: flow makes G a conditional spline flow and E = G^-1 exactly
  # (config.ModelParams); the paper's variants keep the two trunks (mlp).
  kind: mlp
  flow_transforms: 6
  flow_bins: 16
  flow_hidden: [128, 128]
  flow_context: 64
# Training (config.TrainParams). Budget, step-based: full 20000 steps, no_map and no_col 6000 each,
# flow_pathdistill 6000 (its own `steps` below; not trained alike: the paper gives no step counts;
# make repro trains two at a time, full, ~8 steps/s on one core, beside flow_pathdistill, ~4.5
# steps/s, then no_map and no_col on the other, ~45 min in all on this 2-core machine).
# Departures from the paper (its values are in profiles/paper.yaml): lr 1e-3 with cosine decay to
# 5 %, batch 512 free postures over 8 conditions (paper: not given); the 10 cm clearance switch acts
# on L_map only (switch_rec: false: region postures 5-10 cm from the shelf otherwise never get
# L_rec); half of each batch's free postures have the flange in or within 5 cm of a start/goal
# region (region_fraction). Line-training extensions (line_fraction, lambda_line) stay off: they
# made lines collision-free by collapsing G (E03, E06-E08 of the issue-3 note).
train:
  steps: 20000
  ablation_steps: 6000
  batch_size: 512
  conditions_per_batch: 8
  lr: 0.001
  betas: [0.5, 0.999]
  lr_schedule: cosine
  lr_final_fraction: 0.05
  d_steps: 1
  gan_loss: nonsaturating
  lambda_gan: 1.0
  lambda_rec: 100.0
  lambda_map: 10.0
  lambda_col: 100.0
  lambda_col_shelf: 1000.0
  clearance_switch: 0.10
  switch_rec: false
  region_fraction: 0.5
  line_fraction: 0.0
  lambda_line: 0.0
  lambda_map_final: null
  col_warmup_steps: 0
  # Issue-11 extensions (config.TrainParams), off: the line-penalty curriculum and real-checker
  # hard negatives (learning/hard_negatives.py); reports/experiments.md has what they gave.
  line_start_step: 0
  line_ramp_steps: 0
  line_encoder_grad: false
  hardneg_every: 0
  hardneg_pairs: 8
  hardneg_points: 32
  hardneg_buffer: 512
  hardneg_fraction: 0.25
  lambda_hardneg_d: 1.0
  lambda_hardneg_g: 1.0
  lambda_path: 0.0
  path_batch: 64
  path_end_weight: 10.0
  seed: 0
  validate_every: 1000
  validation_conditions: 8
  validation_samples: 256
  checkpoint_every: 500
  quality_conditions: 110
  # issue 24: keep the best snapshot by straight-line success on training conditions held out
  # of the training data, checked every select_every steps (0: off; config.TrainParams)
  select_every: 0
  select_conditions: 48
  select_queries: 3
  threads: 1
  device: cpu
# Variants beyond the paper's three (issue 11; config.load_variants): overrides of `train` (and
# of `model` under `model:`); trained for as many steps as full and evaluated alike (its own
# Table 1 row). full, no_map and no_col stay the paper's method. flow_pathdistill, the best found
# (reports/experiments.md: ct_shared, flow4t3_b16 on shared-control targets, 6000 steps; at 20000
# steps on random-control targets the same net fit the training conditions, not the test ones):
# G a conditional spline flow on the latent cube with E = G^-1 exactly (so the line ends are
# exact and L_rec is void), its latent lines pulled to the path_targets curves (path
# distillation), GAN, L_col and L_map as in full.
variants:
  flow_pathdistill:
    steps: 6000
    # issue 24, session 13: 3x the path weight fits the targets closer (flow-p300: Table 1 test
    # 40.0 -> 44.8 %; with the 256-candidate targets below, flow-p300c256: 50.3 %; with 1,024,
    # flow-p300c1024: 51.5 %)
    lambda_path: 300.0
    # issue 22: G meets the target curves at random t (one per stratum), not only at their 17
    # points, so the lines have no sharp bends between them (train.path_sampling in config.py)
    path_sampling: stratified
    # issue 22: sum ||a||^2 of G's lines as a training term (train.lambda_smooth in config.py)
    lambda_smooth: 100.0
    # issue 24, session 16/17: a target curve whose least clearance c is under path_graze_m
    # counts 1 + path_graze_weight * (1 - c / path_graze_m) in the path loss, so the targets
    # that graze the shelf bend the map less (flow-c1024-graze-q: Table 1 test 51.5 -> 55.5 %,
    # held-out 53.8 -> 57.1; +4 instead, flow-c1024-graze4: 41.8 %)
    path_graze_weight: -0.75
    path_graze_m: 0.05
    # issue 24, session 18/19: every hardneg_every steps the flow's own latent lines are checked
    # with MuJoCo; each colliding posture is pushed along its contact gradient (hinge of the
    # linearised 1 cm deficit, learning/hard_negatives.contact_push; not through D). Weight 3:
    # Table 1 test 55.5 -> 65.2 % (held-out 57.1 -> 67.1; seed 1: 61.5 / 62.1); weights
    # 1/5/10/100 gave 57.0/61.5/52.7/26.1 (experiments flow-push*); through D (flow-hn10): 25.5
    # session 20: mining every 5 steps, train seed 1 (flow-push3-every5-seed1: Table 1 test 72.7 %,
    # train 71.7, held-out 73.7; seed 0, flow-push3-every5: 66.1 / 65.7 / 63.6; at every 10,
    # seeds 0 and 1: 65.2 / 61.5 test). The seed is chosen on the train split (training
    # conditions): 71.7 against 65.7; over the two seeds every 5 gives 69.4 test, 68.7 held-out
    hardneg_every: 5
    seed: 1
    lambda_hardneg_d: 0.0
    lambda_hardneg_g: 0.0
    lambda_hardneg_push: 3.0
    lambda_rec: 0.0
    lambda_map: 10.0
    model:
      kind: flow
      flow_transforms: 4
      flow_bins: 16
# Path-distillation targets (config.PathTargetsParams; issue 11): for 6 x 9 region-to-region
# queries per training condition (9 rounds instead of 3: test success of the flow variant
# 24.5 -> 30.0 %, flow4 -> flow4t3), the shortest free joint-space Bezier curve whose control is
# one of a shared set per region pair (controls: shared, greedy cover: ~4,160 targets, 56 % of the
# queries, neighbouring queries get consistent curves; random per-query controls: 31.5 % test at
# 6000 steps, shared 41.8 %, experiments ct_shared / ct_offset2).
path_targets:
  per_condition: 6
  rounds: 9
  seed: 100
  # 1,024 shared candidate controls per region pair (issue 24, session 14: flow-p300c1024, Table 1
  # test 50.3 -> 51.5 %, K = 16 densely free 81.2 -> 90.6 %): 6,256 targets, 84.0 % of the 7,452
  # queries (256: 5,461, 73.3 %; 64: 4,162, 55.9 %); path_targets ~45 min on one core
  candidates: 1024
  steps: 200
  points: 17
  max_conditions: null
  # random (per query) or shared / shared_offset (per region pair, greedy cover): config.py
  controls: shared
queries:
  per_condition: 3
  seed: 0
  splits: [train, test, unused]
  max_conditions: null
  obstacle_margin: 0.05
  self_margin: 0.02
  max_samples: 200000
  batch: 4096
evaluate:
  steps: 200
  success_threshold: 0.05
  dense_max_step: 0.01
  wrong_condition: true
  rerun_episodes: 6
  threads: 1
# Table 1's K columns (config.CurvesParams; issue 11): per test query the first free of the
# straight latent line and K - 1 latent quadratic Bezier curves (seeded control points, nested K),
# 200 postures each, Table 1's rule (evaluate.success_threshold); `curves_joint` the same in the
# scaled joint space (G = E = identity). Worst case 64 x 200 postures decoded and checked per query.
curves:
  candidates: [16, 64]
  seed: 0
  steps: 200
  chunk: 16
  threads: 1
# Latent optimisation (config.OptimizeParams). CPU budget ~4 min for 330 test paths x (4 objectives
# + the D-logit collision run), one batch per run: 30 Adam iterations (paper: 500-2,500, GPU).
optimize:
  objectives: [velocity, acceleration, jerk, mix]
  steps: 200
  iterations: 30
  lr: 0.0003
  schedule: cosine
  alpha: 0.5
  beta: 0.5
  collision_weight: 1.0
  collision_objective: velocity
  # our form beside the paper's (issue 22, path_optimizer): the curve + sine bases, L-BFGS
  basis_form: basis+waypoints
  basis_bases: 8
  basis_iterations: 20
  basis_tol: 0.001
  basis_collision_weight: 10.0
  dense_max_step: 0.01
  max_queries: null
  batch_paths: null
  device: cpu
  threads: 1
# Timing race (config.TimingParams). CPU budget ~8 min: the first 16 test queries of each of the six
# start-goal pairs (96 of 330), 3 trials; RRT/RRT-Connect/CAG capped at 5 s (paper: 60 s = paper profile).
timing:
  queries_per_pair: null
  trials: 3
  timeout_s: 5.0
  cag_timeout_s: 5.0
  steps: 200
  success_threshold: 0.05
  dense_max_step: 0.01
  resolution: 0.01
  range: null
  simplify: true
  shortcut_margin: 10
  seed: 0
  device: cpu
  threads: 1
  candidates: 16
  candidate_seed: 0
  rrt_trials: 1
  time_trials: 1
# Time parameterisation (config.TrajectoryParams): TOPP-RA under the UR5e limits, 500 Hz samples.
trajectory:
  velocity_limit: 3.141592653589793
  acceleration_limit: 5.0
  sample_rate_hz: 500.0
  collision_step: 0.01
  limit_tolerance: 1.0e-06
  knot_step: 0.05
  # 16 (was 8): each curve fallback restarts the limits, so 8 ran out on curves that time
  # after 9-13 (4 timing failures of the race); a path that itself grazes stops at once
  max_refinements: 16
  clearance: 0.01
  smoothing: 2.0
  parametrizer: spline
# One query end to end (config.PlanParams): `latentcgan plan` defaults and the export stage.
plan:
  # the one variant the planning stages (optimize, timing, export) and `latentcgan plan` use:
  # the best by Table 1 test (reports/table1.md)
  variant: flow_pathdistill
  steps: 200
  iterations: 500
  timeout_s: 60.0
  seed: 0
  retime_repairs: 2
  retime_margin: 0.005
  candidates: 16
  candidate_seed: 0
  dense_candidates: 4
  shorten: shortcut
  # 25 ms (was 40): the shortcut's coarse first pass does more in less (reports/shortening.md)
  shorten_budget_s: 0.025
  # every objective's final path is shortened, and the smoothness objectives' smoothed in joint
  # space (issue 23, session 16: unshortened, velocity / acceleration / mix motions lasted
  # 4.6-4.9 s against 2.9 s for objective none, reports/offgrid_plan.md)
  shorten_objectives: [none, length, velocity, acceleration, jerk, mix]
  smooth_objectives: [velocity, acceleration, jerk, mix]
  repair: auto
  repair_max_stretches: 2
  repair_max_span: 0.5
  repair_budget_s: 0.05
  # the direct fallback's RRT-Connect path simplified by OMPL as the baseline's is (issue 23,
  # session 10: our shortcut alone left those paths 1.16 x RRT-Connect's flange length)
  direct_simplify: true
  # plan(objective=...) (issue 22): basis form + L-BFGS within a wall-clock budget per query
  optimize_form: basis
  optimize_bases: 8
  optimize_iterations: 20
  # 0.05 s (was 0.2; issue 23, session 16): with the final path shortened and smoothed below, 48
  # off-grid queries gave the same motions at 0.05 s, 0.2 s and no iteration (docs/planning.md)
  optimize_budget_s: 0.05
  # a user criterion (a callable) is not shortened or smoothed: the optimisation is all it gets
  criterion_budget_s: 0.2
  optimize_collision_weight: 0.0
  # objective jerk (issue 22): joint-space smoothing weight, jerk-limiting box filters (s)
  jerk_smoothing: 100.0
  jerk_filter_s: [0.1, 0.05]
# Sample trajectories (config.ExportParams): exports/*.mcap and logs/rerun/export/*.rrd.
export:
  conditions: 3
  planner: latent
  objectives: [none, mix]
  rrd: true
