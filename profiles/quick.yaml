# A quick look at the whole pipeline: half the training steps of the default and a 96-query,
# 2-trial timing race. Estimated ~30 min on this 2-core machine from the default run's stage
# times (trainings two at a time ~13 min, optimize ~6.5 min, timing ~3 min); not yet timed whole.
train:
  steps: 3000
  ablation_steps: 1500
timing:
  queries_per_pair: 16
  trials: 2
