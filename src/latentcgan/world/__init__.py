"""The world: the MuJoCo scene of the UR5e and the shelf (collision kinds, clearance,
kinematics, depth image), the grid of shelf conditions and its split, the start/goal regions,
the planning queries drawn in them and the labelled posture dataset. The bottom layer: it
imports only the cross-cutting modules (``config``, ``files``, ``errors``, ``hardware``)."""
