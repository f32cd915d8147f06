"""DVC stage `collect`: labelled random postures -> data/dataset/, metrics/collect.json."""

from latentcgan.config import CollectParams, load_section
from latentcgan.files import write_metrics
from latentcgan.world.dataset import collect

if __name__ == "__main__":
    params = load_section("collect", CollectParams)
    write_metrics("metrics/collect.json", collect(params, "data/dataset"), ["checks_per_second"])
