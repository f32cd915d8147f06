"""``reports/table1.md``: the paper's Table 1 and wrong-condition figure beside ours.

Reads the ``metrics/evaluate/<variant>.json`` files (:func:`latentcgan.evaluate.evaluate_model`)
and renders Markdown; numbers are success % with the collision-free % in brackets, as in the
paper.
"""

from __future__ import annotations

from latentcgan.evaluate import PAPER_TABLE1, PAPER_WRONG_CONDITION_DROP, VARIANTS

LABELS = {"full": "full", "no_map": "w/o L_map", "no_col": "w/o L_col"}


def _cell(split: dict | None) -> str:
    if not split or split.get("n", 0) == 0:
        return "–"
    return f"{split['success_pct']:.1f} ({split['collision_free_pct']:.1f})"


def _paper(variant: str, split: str) -> str:
    pair = PAPER_TABLE1.get(variant, {}).get(split)
    return f"{pair[0]:.1f} ({pair[1]:.1f})" if pair else "–"


def table1_markdown(metrics: dict[str, dict]) -> str:
    """Markdown report from ``{variant: metrics}`` (missing variants are left out)."""
    variants = [v for v in VARIANTS if v in metrics]
    out = [
        "# Table 1: straight-line planning in the latent space",
        "",
        "Success % (collision-free % in brackets): 200 postures on the straight line between",
        "E(start) and E(goal), none colliding, and flange reconstruction error < 5 cm at both",
        "ends. Queries: 3 per condition on the 138 train, 110 test and 247 unused (held-out, not",
        "in the paper) grid conditions; this run: " + _counts(metrics, variants) + ".",
        "Generated from `metrics/evaluate/<variant>.json`.",
        "",
        "| variant | Train (ours) | Train (paper) | Test (ours) | Test (paper) | Held-out (ours) |",
        "|---|---|---|---|---|---|",
    ]
    for v in variants:
        s = metrics[v]["splits"]
        out.append(
            f"| {LABELS[v]} | {_cell(s.get('train'))} | {_paper(v, 'train')} | "
            f"{_cell(s.get('test'))} | {_paper(v, 'test')} | {_cell(s.get('unused'))} |"
        )
    out += [
        "",
        "## Details (test split)",
        "",
        "| variant | queries | reached (both ends < 5 cm) % | median rec. error (cm) | "
        "E(start), E(goal) outside [0, 1]^6 % | successes free under the dense check | "
        "paths with self / env / shelf collision | model step |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for v in variants:
        t = metrics[v]["splits"].get("test")
        if not t:
            continue
        med = t["reconstruction_error_median_m"]
        dense = f"{t['dense_free_of_success']} / {t['success']}"
        kinds = (
            f"{t['paths_with_self_collision']} / {t['paths_with_env_collision']} / "
            f"{t['paths_with_shelf_collision']}"
        )
        out.append(
            f"| {LABELS[v]} | {t['n']} | {t['reached_pct']:.1f} | "
            f"{100 * med:.1f} | {t.get('codes_outside_cube_pct', '–')} | {dense} | {kinds} | "
            f"{metrics[v].get('model_step', '–')} |"
        )
    out += [
        "",
        "The paper checks only the 200 postures; the dense check re-checks the successful",
        "paths between them (no joint moves more than "
        f"{_dense_step(metrics, variants)} rad between checked postures).",
        "",
        "## Wrong condition",
        "",
        "Every test query planned with the depth image of the farthest other test condition",
        "(x, y, h scaled by the grid spans); collisions checked in the true scene.",
        "",
        "| variant | test success % (matched) | success % (wrong image) | "
        "successes lost / gained | drop (points) | paper drop |",
        "|---|---|---|---|---|---|",
    ]
    for v in variants:
        w = metrics[v].get("wrong_condition")
        if not w:
            continue
        paper = f"{PAPER_WRONG_CONDITION_DROP:+.1f}" if v == "full" else "–"
        out.append(
            f"| {LABELS[v]} | {w['matched_success_pct']:.1f} | {w['success_pct']:.1f} | "
            f"{w.get('lost', '–')} / {w.get('gained', '–')} | {w['drop_points']:+.1f} | {paper} |"
        )
    return "\n".join(out) + "\n"


def _dense_step(metrics: dict, variants: list[str]) -> str:
    for v in variants:
        step = metrics[v].get("params", {}).get("dense_max_step_rad")
        if step is not None:
            return f"{step}"
    return "?"


def _counts(metrics: dict, variants: list[str]) -> str:
    if not variants:
        return "no metrics"
    splits = metrics[variants[0]]["splits"]
    names = {"train": "train", "test": "test", "unused": "held-out"}
    return ", ".join(f"{splits[k]['n']} {names[k]}" for k in names if k in splits)
