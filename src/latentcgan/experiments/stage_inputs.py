"""The shared preamble of the ``optimize`` and ``timing`` stages: their params, the model of
the chosen variant, the queries, the depth images and one scene, loaded the same way."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from latentcgan.config import PlanParams, load_section, to_dict
from latentcgan.files import load_npz
from latentcgan.learning.models import LatentModel, load_model
from latentcgan.world.queries import Queries, load_queries
from latentcgan.world.scene import Scene


@dataclass(frozen=True)
class StageInputs:
    """What a planning experiment stage reads: ``params`` (a frozen params dataclass with
    ``threads``), the ``variant`` (``plan.variant``) and its ``model``, all ``queries``,
    ``depth`` (495, 60, 80) in grid order and a ``scene``."""

    stage: str
    params: Any
    variant: str
    model: LatentModel
    queries: Queries
    depth: np.ndarray
    scene: Scene

    def episode_header(self) -> dict:
        """The header record of the stage's episode log (run identity and resolved params)."""
        run = {"stage": self.stage, "variant": self.variant, "model_step": self.model.step}
        return {"run": run, "params": to_dict(self.params)}


def load_stage_inputs(stage: str, section: str, params_type: type) -> StageInputs:
    """Load params section ``section`` as ``params_type``, set torch's thread count from it and
    load the model ``models/<plan.variant>/model.pt``, ``data/queries.npz`` and
    ``data/conditions.npz``."""
    params = load_section(section, params_type)
    variant = load_section("plan", PlanParams).variant
    torch.set_num_threads(params.threads)
    return StageInputs(
        stage=stage,
        params=params,
        variant=variant,
        model=load_model(f"models/{variant}/model.pt"),
        queries=load_queries("data/queries.npz"),
        depth=load_npz("data/conditions.npz")["depth"],
        scene=Scene(),
    )
