# The paper's sizes (network-design table, 50,000 postures); meant for a GPU machine.
collect:
  n_postures: 50000
optimize:
  iterations: 2500
timing:
  queries_per_pair: null
  timeout_s: 60.0
  cag_timeout_s: 60.0
