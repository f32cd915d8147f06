"""``reports/REPORT.md`` and its figures, generated from the pipeline's metrics files.

Inputs (all written by earlier stages): ``metrics/collect.json``, ``metrics/train/<variant>.json``
and the DVCLive curves under ``logs/train/<variant>/plots/metrics``,
``metrics/evaluate/<variant>.json``, ``metrics/optimize.json``, ``metrics/timing.json``,
``metrics/export.json`` with ``exports/index.json`` (one sample trajectory is read back from its
MCAP for the q / q̇ / q̈ figure). A missing input leaves its section saying so rather than failing,
so the report of a partial run is still readable. The tables themselves come from the stages'
own formatters (``table1``, ``table2``, ``table3``), so REPORT.md and reports/table*.md agree.
Wall-clock figures (``metrics/timings/``, Table 3) go to ``reports/timings.md`` only, so that a
rerun on the same inputs leaves REPORT.md byte-identical.
"""

from __future__ import annotations

import json
import os
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from latentcgan.experiments.evaluation import (  # noqa: E402
    PAPER_TABLE1,
    ordered_variants,
    variant_label,
)
from latentcgan.files import save_png, write_text  # noqa: E402

FIGURES = Path("reports/figures")
SPLIT_LABELS = {"train": "train", "test": "test", "unused": "held-out"}


def _load(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def _load_all(folder: Path) -> dict[str, dict]:
    """``{variant: metrics}`` of every ``<variant>.json`` in ``folder``, in Table 1's order."""
    found = {p.stem: m for p in folder.glob("*.json") if (m := _load(p)) is not None}
    return {v: found[v] for v in ordered_variants(found)}


def _save(fig, path: Path) -> Path:
    return save_png(fig, path)


def _demote(markdown: str) -> str:
    """Push a formatter's headings one level down, to nest it under REPORT.md's sections."""
    return "\n".join("#" + line if line.startswith("#") else line for line in markdown.splitlines())


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f} %"


# ------------------------------------------------------------------------------- figures
def scene_figure(path: Path, backends: tuple[str, ...] | None = None) -> Path | None:
    """A rendered view of the scene beside the depth image the networks see.

    The render is off-screen (:mod:`latentcgan.world.render`: EGL, else OSMesa); where neither
    works the left panel says so, with the reason, instead of staying blank."""
    from latentcgan.world.render import BACKENDS, SHOW_POSTURE, render_scene
    from latentcgan.world.scene import Condition, Scene

    condition = (0.65, 0.0, 0.55)
    depth = Scene(Condition(*condition)).depth_image()
    render = render_scene(
        condition, SHOW_POSTURE, backends=BACKENDS if backends is None else backends
    )
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [1.25, 1]})
    if render.image is not None:
        axes[0].imshow(render.image)
        axes[0].set_title(
            f"UR5e on its pedestal, shelf at {condition} m (MuJoCo, {render.backend})", fontsize=9
        )
    else:
        axes[0].set_title("no MuJoCo render: no off-screen OpenGL (EGL / OSMesa)", color="r")
        reason = "\n".join(textwrap.fill(line, 70) for line in render.error.splitlines())
        axes[0].text(0.5, 0.5, reason, ha="center", va="center", fontsize=7)
    axes[0].axis("off")
    im = axes[1].imshow(depth, cmap="viridis", vmin=0, vmax=1)
    axes[1].set_title("condition c: 60 × 80 depth image (hit x, 0.40–0.90 m → 0–1)", fontsize=9)
    fig.colorbar(im, ax=axes[1], fraction=0.035)
    fig.tight_layout()
    return _save(fig, path)


def _read_tsv(path: Path) -> tuple[np.ndarray, np.ndarray] | None:
    try:
        rows = [line.split("\t") for line in path.read_text().splitlines()[1:] if line]
    except FileNotFoundError:
        return None
    if not rows:
        return None
    data = np.array([[float(r[0]), float(r[1])] for r in rows])
    return data[:, 0], data[:, 1]


TRAIN_PANELS = (
    ("losses", ["loss/d_total", "loss/gan_g", "loss/rec", "loss/map", "loss/col"], True),
    (
        "(a) generated postures colliding",
        ["eval/a/generated_any", "eval/a/generated_shelf", "eval/a/uniform_any"],
        False,
    ),
    (
        "(b) flange reconstruction, median cm",
        ["eval/b/median_cm", "eval/rec/ge_flange_cm_median"],
        False,
    ),
    (
        "(c)/(d) latent lines",
        ["eval/c/success", "eval/c/collision_free", "eval/d/line_colliding_fraction"],
        False,
    ),
)


def training_figure(logs: Path, path: Path) -> Path | None:
    """Loss terms and validation metrics against the step, one row per variant."""
    variants = ordered_variants(
        p.name for p in logs.glob("*") if (p / "plots" / "metrics").is_dir()
    )
    if not variants:
        return None
    fig, axes = plt.subplots(len(variants), len(TRAIN_PANELS), figsize=(16, 3.2 * len(variants)))
    axes = np.atleast_2d(axes)
    for r, variant in enumerate(variants):
        base = logs / variant / "plots" / "metrics"
        for c, (title, names, log_y) in enumerate(TRAIN_PANELS):
            ax = axes[r, c]
            for name in names:
                series = _read_tsv(base / f"{name}.tsv")
                if series is not None:
                    ax.plot(*series, label=name.split("/", 1)[1], lw=1.2)
            if log_y:
                ax.set_yscale("symlog", linthresh=1e-2)
            ax.set_title(f"{variant_label(variant)}: {title}", fontsize=9)
            ax.set_xlabel("step", fontsize=8)
            ax.tick_params(labelsize=7)
            if ax.lines:
                ax.legend(fontsize=6)
    fig.tight_layout()
    return _save(fig, path)


def success_figure(evaluate: dict[str, dict], path: Path) -> Path | None:
    """Success and collision-free rates by variant and split, with the paper's bars."""
    if not evaluate:
        return None
    splits = ["train", "test", "unused"]
    fig, ax = plt.subplots(figsize=(9, 3.8))
    width = 0.13
    for vi, variant in enumerate(ordered_variants(evaluate)):
        for si, split in enumerate(splits):
            s = evaluate[variant]["splits"].get(split)
            if not s or not s.get("n"):
                continue
            x = vi + (si - 1) * 2.2 * width
            ax.bar(x - width / 2, s["success_pct"], width, color=f"C{si}", label=None)
            ax.bar(x - width / 2, s["collision_free_pct"], width, color=f"C{si}", alpha=0.3)
            paper = PAPER_TABLE1.get(variant, {}).get(split)
            if paper:
                ax.bar(x + width / 2, paper[0], width, color=f"C{si}", hatch="//", edgecolor="k")
                ax.bar(x + width / 2, paper[1], width, color=f"C{si}", alpha=0.3, hatch="//")
    ax.set_xticks(range(len(evaluate)), [variant_label(v) for v in ordered_variants(evaluate)])
    ax.set_ylabel("% of queries")
    ax.set_ylim(0, 100)
    handles = [plt.Rectangle((0, 0), 1, 1, color=f"C{i}") for i in range(3)]
    handles += [
        plt.Rectangle((0, 0), 1, 1, fc="w", ec="k", hatch="//"),
        plt.Rectangle((0, 0), 1, 1, color="grey", alpha=0.3),
    ]
    labels = [SPLIT_LABELS[s] for s in splits] + ["paper", "collision-free (bracketed)"]
    ax.legend(handles, labels, fontsize=8, ncol=5, loc="upper right")
    ax.set_title("Table 1: straight-line success (solid) and collision-free (light), ours vs paper")
    fig.tight_layout()
    return _save(fig, path)


def table2_figure(optimize: dict | None, path: Path) -> Path | None:
    """Relative change of Σ‖v‖², Σ‖a‖², Σ‖j‖² per objective (ours) beside the paper's."""
    if not optimize:
        return None
    from latentcgan.experiments.optimization import PAPER_TABLE2

    objectives = ["velocity", "acceleration", "jerk", "mix"]
    terms = ["v", "a", "j"]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6), sharey=True)
    paper_before = PAPER_TABLE2.get("none")
    for ti, term in enumerate(terms):
        ax = axes[ti]
        ours, paper = [], []
        for obj in objectives:
            rel = optimize["rows"].get(obj, {}).get("relative_change", {}).get(term)
            ours.append(np.nan if rel is None else 100 * rel)
            p = PAPER_TABLE2.get(obj)
            if p is not None and paper_before is not None:
                paper.append(100 * (p[ti][0] / paper_before[ti][0] - 1))
            else:
                paper.append(np.nan)
        x = np.arange(len(objectives))
        ax.bar(x - 0.2, ours, 0.4, label="ours")
        ax.bar(x + 0.2, paper, 0.4, label="paper", hatch="//", fc="w", ec="k")
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xticks(x, objectives, fontsize=8)
        ax.set_title(f"change of Σ‖{term}‖² after optimising", fontsize=9)
    axes[0].set_ylabel("% vs the straight latent line")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def table3_figure(timing: dict | None, path: Path) -> Path | None:
    """Planning time per method and start-goal pair, log scale, with the paper's means."""
    if not timing:
        return None
    from latentcgan.experiments.timing_race import (
        METHOD_LABELS,
        METHODS,
        PAPER_METHOD,
        PAPER_TABLE3,
    )

    pairs = list(timing["pairs"])
    fig, ax = plt.subplots(figsize=(12, 4))
    width = 0.8 / len(METHODS)
    for mi, method in enumerate(METHODS):
        med = [timing["pairs"][p].get(method, {}).get("time_ms", {}).get("median") for p in pairs]
        med = [np.nan if v is None else v for v in med]
        x = np.arange(len(pairs)) + (mi - len(METHODS) / 2 + 0.5) * width
        ax.bar(x, med, width, color=f"C{mi}", label=f"{METHOD_LABELS[method]} (median)")
        paper = []
        for p in pairs:
            row = PAPER_TABLE3.get(tuple(p.split("-")), {}).get(PAPER_METHOD.get(method, method))
            paper.append(np.nan if row is None else row[1])  # (success, mean ms, sd, ...)
        ax.scatter(x, paper, marker="_", s=200, color="k", zorder=3)
    ax.scatter([], [], marker="_", s=200, color="k", label="paper (mean)")
    ax.set_yscale("log")
    ax.set_xticks(range(len(pairs)), pairs, fontsize=8)
    ax.set_ylabel("planning time [ms]")
    ax.legend(fontsize=7, ncol=3)
    ax.set_title("Table 3: planning time per start–goal pair (log scale)")
    fig.tight_layout()
    return _save(fig, path)


def trajectory_figure(index: dict | None, path: Path) -> Path | None:
    """q, q̇, q̈ of the first exported trajectory against the UR5e limits (read from its MCAP)."""
    if not index or not index.get("trajectories"):
        return None
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    entry = next((t for t in index["trajectories"] if t.get("ok")), None)
    mcap_file = next((f for f in (entry or {}).get("files", []) if f.endswith(".mcap")), None)
    if mcap_file is None or not Path(mcap_file).is_file():
        return None
    t, q, qd = [], [], []
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, message, msg in reader.iter_decoded_messages(topics=["/joint_states"]):
            t.append(message.log_time * 1e-9)
            q.append(list(msg.position))
            qd.append(list(msg.velocity))
    t, q, qd = np.array(t), np.array(q), np.array(qd)
    t -= t[0]
    qdd = np.gradient(qd, t, axis=0)
    vmax = index.get("velocity_limit_rad_s", np.pi)
    amax = index.get("acceleration_limit_rad_s2", 5.0)
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for ax, data, label, limit in (
        (axes[0], q, "q [rad]", None),
        (axes[1], qd, "dq/dt [rad/s]", vmax),
        (axes[2], qdd, "d²q/dt² [rad/s²]\n(finite diff.)", amax),
    ):
        for j in range(data.shape[1]):
            ax.plot(t, data[:, j], lw=1, label=f"joint {j + 1}")
        if limit is not None:
            for s in (-1, 1):
                ax.axhline(s * limit, color="r", ls="--", lw=0.8)
        ax.set_ylabel(label, fontsize=8)
    axes[0].legend(fontsize=7, ncol=6)
    axes[0].set_title(
        f"{Path(mcap_file).name}: {entry.get('planner')} planner, objective "
        f"{entry.get('objective')}, TOPP-RA at 500 Hz (limits dashed)"
    )
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    return _save(fig, path)


# ------------------------------------------------------------------------------- markdown
def collect_section(collect: dict | None) -> str:
    if not collect:
        return "## Data\n\n(metrics/collect.json missing: the collect stage has not run.)\n"
    f, p = collect["fraction"], collect["paper_fraction"]
    return "\n".join(
        [
            "## Data (`collect`)",
            "",
            f"{collect['postures']:,} uniform postures, each labelled for the "
            f"{collect['conditions']} training conditions ({collect['labels']:,} labels).",
            "",
            "| colliding fraction | ours | paper |",
            "|---|---|---|",
            f"| any | {_pct(f['any'])} | {_pct(p['any'])} |",
            f"| self or floor/pedestal | {_pct(f['self_or_env'])} | {_pct(p['self_or_env'])} |",
            f"| shelf | {_pct(f['shelf'])} | {_pct(p['shelf'])} |",
            "",
            "Why ours collide more often: with θ2 ∈ [−120°, 120°], every θ2 above ~30° points the "
            "upper arm below the horizontal far enough for the elbow (0.425 m from a shoulder "
            "0.26 m above the floor) to reach the floor — 37.5 % of the θ2 range before the "
            "forearm and wrist add theirs; the shelf fraction, which does not depend on the "
            "floor, matches the paper's.",
            "",
        ]
    )


def training_section(train: dict[str, dict], figure: Path | None) -> str:
    out = ["## Training (`train@<variant>`)", ""]
    if not train:
        return "\n".join(out + ["(no metrics/train/*.json: the train stages have not run.)", ""])
    out += [
        "Quality on held-out test conditions at the end of training: (a) colliding fraction "
        "of G(z, c) for uniform z beside that of uniform postures, (b) median flange "
        "reconstruction error ‖FK(G(E(θ,c),c)) − FK(θ)‖ of free region postures and the "
        "fraction under 5 cm, (c) straight-line success, (d) mean colliding fraction along "
        "the lines.",
        "",
        "| variant | steps | (a) G(z,c) colliding | (a) uniform | (b) median cm | "
        "(b) < 5 cm | (c) success | (d) colliding along lines |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for v in ordered_variants(train):
        m = train.get(v)
        if not m:
            continue
        q = m.get("quality_test") or m.get("validation") or {}
        out.append(
            f"| {variant_label(v)} | {m.get('steps', '–')} | "
            f"{_pct(q.get('a/generated_any'))} | {_pct(q.get('a/uniform_any'))} | "
            f"{q.get('b/median_cm', float('nan')):.1f} | {_pct(q.get('b/under_5cm'))} | "
            f"{_pct(q.get('c/success'))} | {_pct(q.get('d/line_colliding_fraction'))} |"
        )
    if figure:
        out += ["", f"![training curves](figures/{figure.name})"]
    return "\n".join(out + [""])


#: Screenshots of the Rerun viewer (``make screenshots``; committed, not written by a stage).
SCREENSHOTS = (
    (
        "rerun_export.png",
        "an exported trajectory (`logs/rerun/export/`), time cursor half-way: the robot's meshes "
        "on the way into the shelf, the flange path (yellow), the depth image and the paths; "
        "q, q̇, q̈ with their limits (grey) on the right",
    ),
    (
        "rerun_episode.png",
        "an evaluated episode (`logs/rerun/evaluate_full/`) with colliding postures: red markers "
        "at the flange of every colliding posture, a red label with the collision kinds while the "
        "posture under the cursor collides, the start (green) and goal (blue) regions; the "
        "verdict, the joint "
        "path, the colliding flag and the shelf clearance per waypoint on the right",
    ),
    (
        "rerun_mcap.png",
        "an exported MCAP file opened in Rerun as it is: the robot built from "
        "`/robot_description` and `/tf`, the joint states; Rerun does not draw the shelf's "
        "`foxglove_msgs/SceneUpdate` (Foxglove does)",
    ),
)


def viewer_section(figures: Path = FIGURES) -> str:
    """The Rerun viewer's screenshots that exist under ``figures`` (``make screenshots``)."""
    shots = [(name, text) for name, text in SCREENSHOTS if (figures / name).is_file()]
    out = ["## The recordings in the Rerun viewer", ""]
    if not shots:
        return "\n".join(out + ["(no screenshots: `make screenshots` takes them.)", ""])
    out += [
        "Screenshots of the Rerun viewer (rerun-sdk's own viewer, headless, time cursor "
        "half-way), taken by `make screenshots` from `logs/rerun/` and `exports/` (committed "
        "by hand: they are not outputs of this stage and may be from an earlier run):",
        "",
    ]
    for name, text in shots:
        out += [f"- {text}:", "", f"  ![{name}](figures/{name})", ""]
    return "\n".join(out)


def _params(section: str, cls):
    from latentcgan.config import load_section

    return load_section(section, cls)


def build_report(root: Path = Path(".")) -> str:
    """Write the figures and return REPORT.md's text (paths relative to ``root``)."""
    os.chdir(root)
    metrics = Path("metrics")
    collect = _load(metrics / "collect.json")
    train = _load_all(metrics / "train")
    evaluate = _load_all(metrics / "evaluate")
    curves = _load_all(metrics / "curves")
    optimize = _load(metrics / "optimize.json")
    timing = _load(metrics / "timing.json")
    export = _load(metrics / "export.json")
    index = _load(Path("exports/index.json"))

    figs = {
        "scene": scene_figure(FIGURES / "scene.png"),
        "training": training_figure(Path("logs/train"), FIGURES / "training.png"),
        "success": success_figure(evaluate, FIGURES / "table1_success.png"),
        "table2": table2_figure(optimize, FIGURES / "table2_changes.png"),
        "table3": table3_figure(timing, FIGURES / "table3_times.png"),
        "trajectory": trajectory_figure(index, FIGURES / "trajectory.png"),
    }
    out = [
        "# latentcgan: reproduction report",
        "",
        "Generated by the `report` stage from the metrics files of the last `dvc repro`; every "
        "number below is ours unless marked *paper*. The protocol: `docs/pipeline.md` and "
        "`docs/world.md`; the machine each stage ran on: `timings.md`.",
        "",
        "![scene](figures/scene.png)",
        "",
        collect_section(collect),
        training_section(train, figs["training"]),
    ]
    if evaluate:
        from latentcgan.experiments.evaluation import table1_markdown

        out += [_demote(table1_markdown(evaluate, curves)), ""]
        if figs["success"]:
            out += [f"![Table 1 as bars](figures/{figs['success'].name})", ""]
    else:
        out += ["## Table 1", "", "(no metrics/evaluate/*.json: the stages have not run.)", ""]

    if optimize:
        from latentcgan.config import OptimizeParams
        from latentcgan.experiments.optimization import table2_markdown

        out += [_demote(table2_markdown(optimize, _params("optimize", OptimizeParams)))]
        if figs["table2"]:
            out += ["", f"![Table 2 as bars](figures/{figs['table2'].name})", ""]
    else:
        out += ["## Table 2", "", "(metrics/optimize.json missing.)", ""]

    out += [
        "## Table 3 (timing race)",
        "",
        "Table 3 is wall clock through and through: it is in [timings.md](timings.md) with every "
        "other wall-clock and throughput figure of the run, so that rerunning the pipeline on the "
        "same inputs changes only that file, `reports/table3.md`, `metrics/timing.json` and "
        "`metrics/timings/`."
        + ("" if timing else " (metrics/timing.json missing: the timing stage has not run.)"),
        "",
    ]
    out += [viewer_section(FIGURES)]
    out += ["## Timed trajectories (`export`)", ""]
    if export:
        out += ["| quantity | value |", "|---|---|"]
        out += [f"| {k.split('/', 1)[-1]} | {v} |" for k, v in sorted(export.items())]
        if figs["trajectory"]:
            out += ["", f"![sample trajectory](figures/{figs['trajectory'].name})"]
    else:
        out += ["(metrics/export.json missing.)"]
    return "\n".join(out).rstrip() + "\n"


def timings_report(timing: dict | None, figures: dict) -> str:
    """``reports/timings.md``: every wall-clock and throughput figure of the last run (stage
    times, training steps/s, collision checks/s, optimisation and export times, Table 3)."""
    t = Path("metrics/timings")
    collect = _load(t / "collect.json") or {}
    train = _load_all(t / "train")
    evaluate = _load_all(t / "evaluate")
    curves = _load_all(t / "curves")
    optimize = _load(t / "optimize.json") or {}
    export = _load(t / "export.json") or {}
    machine = (timing or {}).get("machine") or optimize.get("machine") or "not recorded"
    out = [
        "# latentcgan: wall-clock figures of the last run",
        "",
        "Generated by the `report` stage from `metrics/timings/` and `metrics/timing.json`. "
        "These figures change from run to run and machine to machine; everything else in "
        f"`reports/` does not. Machine: {machine}.",
        "",
        "| stage | quantity | value |",
        "|---|---|---|",
    ]
    if "checks_per_second" in collect:
        out.append(f"| collect | collision checks / s | {collect['checks_per_second']:,.0f} |")
    for v, m in train.items():
        out.append(f"| train@{v} | minutes | {m.get('seconds', 0) / 60:.1f} |")
        if m.get("steps_per_second"):
            out.append(f"| train@{v} | steps / s | {m['steps_per_second']:.2f} |")
    for v, m in evaluate.items():
        total = (m.get("seconds") or {}).get("total")
        if total is not None:
            out.append(f"| evaluate@{v} | seconds | {total} |")
    for v, m in curves.items():
        total = (m.get("seconds") or {}).get("total")
        if total is not None:
            stage = "curves_joint" if v == "joint_space" else f"curves@{v}"
            out.append(f"| {stage} | seconds | {total} |")
    for name, row in sorted((optimize.get("rows") or {}).items()):
        if row.get("seconds") is not None:
            out.append(f"| optimize ({name}) | seconds, all paths | {row['seconds']:.1f} |")
            if row.get("seconds_per_path") is not None:
                per_path = 1e3 * row["seconds_per_path"]
                out.append(f"| optimize ({name}) | ms per path | {per_path:.0f} |")
    for key, value in sorted(export.items()):
        out.append(f"| export | {key.split('/', 1)[-1]} | {value:.1f} |")
    out.append("")
    if timing:
        from latentcgan.config import TimingParams
        from latentcgan.experiments.timing_race import table3_markdown

        out += [_demote(table3_markdown(timing, _params("timing", TimingParams), machine))]
        if figures.get("table3"):
            out += ["", f"![Table 3 times](figures/{figures['table3'].name})"]
        if Path(FIGURES / "timing_growth.png").is_file():
            out += ["", "![cost growth](figures/timing_growth.png)", ""]
    else:
        out += ["## Table 3", "", "(metrics/timing.json missing.)", ""]
    return "\n".join(out).rstrip() + "\n"


def write_report(
    path: Path = Path("reports/REPORT.md"), timings_path: Path = Path("reports/timings.md")
) -> None:
    """Build REPORT.md (deterministic) and timings.md (wall clock); write both atomically."""
    text = build_report()
    timing = _load(Path("metrics/timing.json"))
    figures = {"table3": FIGURES / "table3_times.png" if timing else None}
    write_text(path, text)
    write_text(timings_path, timings_report(timing, figures))
