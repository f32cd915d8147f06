"""Experiments: one module per thing the pipeline measures, each with the renderer of its table
beside the code that measures it: the straight-line evaluation (Table 1), the latent
optimisation (Table 2), the timing race (Table 3), the sample exports, and the report that puts
them beside the paper. The top library layer: may import every layer below; nothing but ``cli``,
``pipeline/`` and ``benchmarks/`` imports it."""
