# A quick look at the whole pipeline: 3,000 training steps (the default trains full 20,000;
# ablations 1,500 instead of 6,000, flow_pathdistill 3,000 instead of 6,000) and a 96-query,
# 2-trial timing race. Estimated ~35 min on this 2-core machine from the default run's stage
# times (trainings two at a time ~13 min, path_targets ~5, optimize ~6.5, timing ~3); not yet
# timed whole.
train:
  steps: 3000
  ablation_steps: 1500
variants:
  flow_pathdistill:
    steps: 3000
timing:
  queries_per_pair: 16
  trials: 2
