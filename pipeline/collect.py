"""DVC stage `collect`: labelled random postures -> data/dataset/, metrics/collect.json."""

from latentcgan.config import CollectParams, load_section
from latentcgan.dataset import collect
from latentcgan.files import write_json

if __name__ == "__main__":
    params = load_section("collect", CollectParams)
    write_json("metrics/collect.json", collect(params, "data/dataset"))
