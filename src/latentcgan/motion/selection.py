"""The planner's own verdict as a training score (issue 24): ``train.select_metric:
candidates`` keeps the snapshot whose K = 16 candidate pass frees most held-out queries.

It lives above the learning layer (it runs :class:`motion.planner.Planner`); pipeline/train.py
hands it to ``learning.train.train(candidate_score=...)``.
"""

from __future__ import annotations

import numpy as np

from latentcgan.config import PlanParams
from latentcgan.learning.quality import EPSILON as SUCCESS_THRESHOLD_M
from latentcgan.learning.quality import QualitySet
from latentcgan.motion.planner import Planner
from latentcgan.world.scene import Scene


def candidate_success(model, qset: QualitySet, scene: Scene | None = None, k: int = 16) -> float:
    """The planner's own verdict on ``qset``'s queries (the (c) queries): the share that
    ``motion.planner.Planner.propose`` with K = ``k`` candidate curves (the default ``plan``
    params otherwise: 200 waypoints, the dense check at 0.01 rad, 4 survivors densely checked)
    answers with a densely free candidate whose ends are within 5 cm of the query's: what the
    timing race calls Ours w/o CAG, K = ``k``. ``model`` is a ``LatentModel``. The training's
    ``select_metric: candidates`` score (``learning.train.train(candidate_score=...)``, passed
    by pipeline/train.py: the learning layer does not import the planner)."""
    scene = scene or Scene(qset.items[0].condition)
    ok = []
    for i, item in enumerate(qset.items):
        scene.set_condition(item.condition)
        planner = Planner(model, PlanParams(candidates=k), scene)
        planner.set_condition(depth=qset.depth[i])
        post = qset.region_postures[i]
        s, g = qset.query[i]
        prop = planner.propose(post[s], post[g], need_path=False)
        err = np.linalg.norm(
            scene.flange_position(prop.ends) - scene.flange_position(post[[s, g]]), axis=1
        )
        ok.append(prop.free and bool((err < SUCCESS_THRESHOLD_M).all()))
    return float(np.mean(ok))
