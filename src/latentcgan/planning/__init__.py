"""Planning: paths in the latent space (straight lines and Adam-optimised curves through G) and
the OMPL side (RRT, RRT-Connect, and CAG, which repairs the colliding stretches of a latent
path). Planners take a model and a scene and return joint paths; they write nothing. May import
``world`` and ``learning`` (and the cross-cutting modules)."""
