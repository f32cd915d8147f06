"""DVC stage `path_targets`: shortest free joint-space curves of region-to-region queries on the
training conditions -> data/path_targets.npz (the targets of path distillation, issue 11)."""

from latentcgan.config import PathTargetsParams, load_section
from latentcgan.files import save_npz, write_json
from latentcgan.planning.bezier import distillation_targets

if __name__ == "__main__":
    params = load_section("path_targets", PathTargetsParams)
    arrays, metrics = distillation_targets(params)
    save_npz("data/path_targets.npz", **arrays)
    write_json("metrics/path_targets.json", metrics)
