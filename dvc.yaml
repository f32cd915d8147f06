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
