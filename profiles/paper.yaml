# The paper's sizes (network-design table, 50,000 postures); meant for a GPU machine.
collect:
  n_postures: 50000
# The paper's network table and losses (config.ModelParams/TrainParams defaults). Not run here:
# no GPU in this project so far; steps is a guess (paper: 3-4 days on an RTX 3070, steps not given).
model:
  trunk: [256, 512, 1024, 1024, 1024, 1024, 1024]
  conv_channels: [4, 4, 8, 8, 16]
  obs_width: 1024
  residual: false
  encoder_margin: null
  batch_norm: true
  standardize_depth: false
train:
  steps: 200000
  ablation_steps: null
  batch_size: 256
  conditions_per_batch: 16
  lr: 0.0001
  lr_schedule: constant
  clearance_switch: 0.10
  switch_rec: true
  region_fraction: 0.0
  line_fraction: 0.0
  lambda_line: 0.0
  lambda_map_final: null
  col_warmup_steps: 0
  validate_every: 5000
  checkpoint_every: 5000
  device: auto
variants:
  flow_pathdistill:
    steps: 200000
optimize:
  iterations: 2500
  device: auto
timing:
  queries_per_pair: null
  device: auto
  timeout_s: 60.0
  cag_timeout_s: 60.0
