# The paper's sizes (network-design table, 50,000 postures); meant for a GPU machine.
collect:
  n_postures: 50000
