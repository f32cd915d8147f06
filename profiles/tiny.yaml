# Tiny sizes for tests: every stage runs in seconds on one CPU core.
collect:
  n_postures: 300
  workers: 1
  shard_size: 200
  chunk_size: 100
queries:
  max_conditions: 2
evaluate:
  rerun_episodes: 2
