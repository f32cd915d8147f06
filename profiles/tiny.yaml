# Tiny sizes for tests: every stage runs in seconds on one CPU core.
collect:
  n_postures: 300
  workers: 1
  shard_size: 200
  chunk_size: 100
model:
  trunk: [16, 16, 16, 16, 16, 16, 16]
  conv_channels: [2, 2, 2, 2, 2]
  obs_width: 16
train:
  steps: 12
  ablation_steps: 6
  batch_size: 32
  conditions_per_batch: 4
  validate_every: 6
  validation_conditions: 1
  validation_samples: 16
  checkpoint_every: 5
  quality_conditions: 2
variants:
  flow_pathdistill:
    steps: 12
queries:
  max_conditions: 2
path_targets:
  max_conditions: 2
  rounds: 1
  candidates: 8
  steps: 40
  points: 5
evaluate:
  rerun_episodes: 2
curves:
  steps: 40
optimize:
  iterations: 20
  steps: 40
timing:
  queries_per_pair: 1
  trials: 2
  timeout_s: 2.0
  cag_timeout_s: 2.0
  steps: 40
  candidates: 4
plan:
  steps: 40
  candidates: 4
  iterations: 20
  timeout_s: 10.0
export:
  conditions: 1
