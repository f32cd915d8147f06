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
