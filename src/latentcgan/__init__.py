"""latentcgan: collision-free UR5e planning in the latent space of a conditional GAN.

``latentcgan.Planner`` (``motion.planner``) is loaded on first use, so importing the package
costs nothing and creates no import cycle.
"""

__version__ = "0.1.0"
__all__ = ["Planner", "__version__"]


def __getattr__(name: str):
    if name == "Planner":
        from latentcgan.motion.planner import Planner

        return Planner
    raise AttributeError(f"module 'latentcgan' has no attribute {name!r}")
