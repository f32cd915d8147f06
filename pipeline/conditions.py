"""DVC stage `conditions`: grid conditions, split and depth images -> data/conditions.npz."""

from latentcgan.config import SceneParams, load_section
from latentcgan.files import save_npz
from latentcgan.world.conditions import conditions_table

if __name__ == "__main__":
    params = load_section("scene", SceneParams)
    save_npz("data/conditions.npz", **conditions_table(supersample=params.depth_supersample))
