"""The training-experiment harness (issue 11): DVC experiments in, ``reports/experiments.md`` out.

An experiment is a ``dvc exp run`` of the short evaluation path — ``evaluate@full`` and what it
needs (``train@full``; data and queries come from the cache) — with params overridden by
``-S``, e.g.::

    dvc exp run -n hn10 -S train.hardneg_every=10 evaluate@full          # now, in the workspace
    dvc exp run --queue -n s16k -S train.steps=16000 evaluate@full       # queued ...
    dvc queue start -j 2                                                 # ... two at a time

(``make experiment NAME=… SET="…"`` wraps the first). ``python -m latentcgan.experiments.sweeps``
then reads ``dvc exp show --json -A``, adds every finished experiment to the committed registry
``reports/experiments.json`` (so results outlive the local experiment refs, which are not
pushed) and writes ``reports/experiments.md`` and ``reports/figures/scaling.png``: each row with
its params diff against its baseline commit, wall time, steps/s, the quick quality figures
(a)–(d) of ``metrics/train/full.json`` and the Table 1 test figure of
``metrics/evaluate/full.json``. The table of the earlier runner (E00–E12, issue 3) is kept
below it, marked as such.

``--default-run VARIANT`` adds the workspace's own run of a variant (``make repro``: its
``metrics/train|evaluate|timings/train/<variant>.json``) as one more row, params diff = the
variant's overrides in ``params.yaml`` (e.g. the default flow run beside its shorter
experiments). A registry row with a ``"curve": "<label>"`` (set by hand, like the notes) is a
point of that configuration's scaling curve in the figure, beside the trunks' (E04) curve.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from latentcgan.files import save_png, write_json, write_text

REGISTRY = Path("reports/experiments.json")
REPORT = Path("reports/experiments.md")
FIGURE = Path("reports/figures/scaling.png")
#: What a row shows, from which metrics file of the experiment.
TRAIN = "metrics/train/full.json"
TRAIN_TIMES = "metrics/timings/train/full.json"
EVALUATE = "metrics/evaluate/full.json"
CURVES = "metrics/curves/full.json"
#: Params that never change a result (so they are left out of the diff).
IGNORED = {"train.threads", "train.device", "collect.workers"}

#: Rows measured before this harness existed (issue 3's runner, issue 11's text), verbatim.
EARLIER = [
    # name, configuration, steps, minutes, (a) %, (b) median cm, (b) < 5 cm %, (c) %, (d),
    # Table 1 test success (collision-free) or None
    ("E00", "paper network + paper losses (plain G/E, switch on both)", 1800, None, 0.0, 80.1, 0, 0.0, 0.000, None),  # noqa: E501
    ("E01", "combo (residual G/E + region_fraction 0.5 + switch on L_map only)", 1800, None, 22.1, 3.1, 68, 0.9, 0.427, None),  # noqa: E501
    ("E02", "combo, batch 256 over 4 conditions", 1800, None, 15.7, 29.1, 17, 0.0, 0.187, None),
    ("E03", "E02 + classifier line penalty (25 % of z on lines, lambda_line 10)", 1800, None, 22.0, 81.8, 0, 0.0, 0.000, None),  # noqa: E501
    ("E04", "combo + E codes in [0.05, 0.95] (the committed default since)", 1800, None, 20.0, 3.2, 70, 0.9, 0.440, None),  # noqa: E501
    ("E05", "combo, no BN + per-pixel standardised depth", 1800, None, 5.2, 31.7, 11, 0.0, 0.136, None),  # noqa: E501
    ("E06", "combo + line penalty lambda_line 10 (batch 512 / 8 cond.)", 1800, None, 20.2, 76.3, 0, 0.0, 0.000, None),  # noqa: E501
    ("E07", "E04 + line penalty lambda_line 100", 1800, None, 9.2, 37.2, 1, 0.0, 0.037, None),
    ("E08", "E05 + line penalty lambda_line 10", 1800, None, 3.7, 64.6, 0, 0.0, 0.000, None),
    ("E09", "E04 + lambda_map cosine 10 -> 1", 1800, None, 19.8, 3.1, 73, 0.0, 0.444, None),
    ("E10", "E04 + line penalty lambda_line 1", 1500, None, 19.6, 5.5, 46, 1.8, 0.429, None),
    ("E11", "E04 with 16 conditions per batch", 1500, None, 22.7, 3.3, 69, 0.9, 0.431, None),
    ("default", "E04 at 6,000 steps (committed default, full run)", 6000, 12.7, 5.5, 4.2, 58.6, 2.7, 0.407, (2.1, 3.3)),  # noqa: E501
    ("E12", "E04 at 16,000 steps", 16000, 35.5, 0.9, 2.9, 84.1, 15.5, 0.144, (6.4, 11.2)),
    ("32k", "E04 at 32,000 steps (issue 11 text)", 32000, 64.0, 0.5, 2.2, 87.0, 24.5, 0.060, (15.5, 18.8)),  # noqa: E501
]  # fmt: skip


def _flatten(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def _file(data: dict, kind: str, path: str) -> dict:
    return ((data.get(kind) or {}).get(path) or {}).get("data") or {}


def experiment_variant(data: dict, base_data: dict) -> str:
    """The variant an experiment trained: the one whose ``metrics/train/<variant>.json``
    differs from its baseline commit's (``make experiment VARIANT=…`` runs
    ``evaluate@<variant>``); ``full`` when none does (or only full's)."""
    for path in sorted((data.get("metrics") or {}).keys()):
        if not (path.startswith("metrics/train/") and path.endswith(".json")):
            continue
        variant = path.removeprefix("metrics/train/").removesuffix(".json")
        if variant != "full" and _file(data, "metrics", path) != _file(base_data, "metrics", path):
            return variant
    return "full"


def variant_files(variant: str) -> tuple[str, str, str, str]:
    """The train metrics, train timings, evaluate metrics and curves metrics (Table 1's K
    columns; ``make experiment`` runs ``curves@<variant>`` too) files of ``variant``."""
    if variant == "full":
        return TRAIN, TRAIN_TIMES, EVALUATE, CURVES
    return (
        f"metrics/train/{variant}.json",
        f"metrics/timings/train/{variant}.json",
        f"metrics/evaluate/{variant}.json",
        f"metrics/curves/{variant}.json",
    )


#: Executor states of ``dvc exp show --json`` whose experiment has no results of its own yet.
UNFINISHED = ("queued", "running")


def parse_exp_show(entries: list[dict]) -> list[dict]:
    """Registry rows from ``dvc exp show --json`` output: one per experiment that has its
    metrics (the baseline commits themselves, failed runs and those still queued or running
    are skipped), each from the
    metrics files of the variant it trained (:func:`experiment_variant`)."""
    rows = []
    for base in entries:
        base_data = base.get("data") or {}
        base_params = _flatten(_file(base_data, "params", "params.yaml"))
        for group in base.get("experiments") or []:
            if (group.get("executor") or {}).get("state") in UNFINISHED:
                continue  # its workspace shows the baseline's metrics until it commits
            for rev in group.get("revs") or []:
                data = rev.get("data") or {}
                variant = experiment_variant(data, base_data)
                paths = variant_files(variant)
                train = _file(data, "metrics", paths[0])
                if not train:
                    continue
                params = _flatten(_file(data, "params", "params.yaml"))
                diff = {
                    k: v
                    for k, v in sorted(params.items())
                    if base_params.get(k) != v and k not in IGNORED
                }
                files = [_file(data, "metrics", f) for f in paths]
                if files[3] == _file(base_data, "metrics", paths[3]):
                    files[3] = {}  # curves not rerun (rows before make experiment ran them)
                row = _row(rev.get("name") or rev.get("rev", "")[:7], rev.get("rev"),
                           base.get("rev"), "dvc exp", diff, files)  # fmt: skip
                if variant != "full":
                    row["variant"] = variant
                rows.append(row)
    return rows


def _row(name: str, rev: str, baseline: str | None, source: str, params: dict, files) -> dict:
    """A registry row from an experiment's (or run's) train metrics, train timings, evaluate
    metrics and (when there) curves metrics ``files``: Table 1 test / train / held-out, the
    wrong-condition drop (points; the paper's 18.5) and the K = 16 candidates' densely free
    success (the planner's candidate pass) beside the training figures."""
    train, times, evaluate, curves = files
    splits = evaluate.get("splits") or {}
    test = splits.get("test") or {}
    q = train.get("quality_test") or {}
    drop = (evaluate.get("wrong_condition") or {}).get("drop_points")
    k16 = (curves.get("at_k") or {}).get("16") or {}
    return {
        "name": name,
        "rev": rev,
        "baseline": baseline,
        "source": source,
        "params": params,
        "steps": train.get("steps"),
        "minutes": (times.get("seconds") or train.get("seconds") or 0) / 60,
        "steps_per_second": times.get("steps_per_second"),
        "a_generated_any_pct": _pct(q.get("a/generated_any")),
        "b_median_cm": q.get("b/median_cm"),
        "b_under_5cm_pct": _pct(q.get("b/under_5cm")),
        "c_success_pct": _pct(q.get("c/success")),
        "d_line_colliding": q.get("d/line_colliding_fraction"),
        "test_success_pct": test.get("success_pct"),
        "test_collision_free_pct": test.get("collision_free_pct"),
        "test_reached_pct": test.get("reached_pct"),
        "train_success_pct": (splits.get("train") or {}).get("success_pct"),
        "heldout_success_pct": (splits.get("unused") or {}).get("success_pct"),
        "wrong_condition_drop": None if drop is None else -drop,
        "k16_dense_pct": k16.get("dense_success_pct"),
    }


def default_run_row(variant: str, name: str, commit: str) -> dict:
    """The workspace's ``make repro`` run of ``variant`` as a registry row (rev
    ``default-run:<variant>:<commit>``, so a later run of another commit adds its own)."""
    from latentcgan.config import load_variants
    from latentcgan.errors import InputError

    variants = load_variants()
    *paths, curves = variant_files(variant)
    missing = [p for p in paths if not Path(p).is_file()]
    if missing:
        raise InputError(f"--default-run {variant}: missing {', '.join(missing)} (run make repro)")
    overrides = dict(variants.get(variant) or {})
    model = overrides.pop("model", None) or {}
    params = {**{f"train.{k}": v for k, v in overrides.items()},
              **{f"model.{k}": v for k, v in model.items()}}  # fmt: skip
    files = [json.loads(Path(p).read_text()) for p in paths]
    files.append(json.loads(Path(curves).read_text()) if Path(curves).is_file() else {})
    rev = f"default-run:{variant}:{commit}"
    return _row(name, rev, commit, "make repro", dict(sorted(params.items())), files)


def _pct(x) -> float | None:
    return None if x is None else 100 * float(x)


def merge(registry: list[dict], new: list[dict]) -> list[dict]:
    """Registry rows plus the new ones; a row with the same experiment rev is replaced."""
    by_rev = {r["rev"]: r for r in registry}
    for row in new:
        old = by_rev.get(row["rev"], {})
        by_rev[row["rev"]] = {**row, "note": old.get("note", row.get("note", ""))}
    return sorted(by_rev.values(), key=lambda r: (r["baseline"] or "", r["name"]))


def _f(x, fmt: str = ".1f") -> str:
    return "–" if x is None else format(x, fmt)


def _diff_text(params: dict) -> str:
    return ", ".join(f"`{k}={json.dumps(v)}`" for k, v in params.items()) or "(baseline params)"


def render(rows: list[dict], figure: Path | None) -> str:
    """``reports/experiments.md`` from the registry rows."""
    out = [
        "# Training experiments",
        "",
        "Generated by `python -m latentcgan.experiments.sweeps` (`make experiments-report`) from "
        "`reports/experiments.json`, which collects every DVC experiment of the short evaluation "
        "path (`dvc exp run -S … evaluate@full`). (a) colliding share of G(z, c) for uniform z; "
        "(b) median flange reconstruction error of free region postures and the share under "
        "5 cm; (c) straight-line success and (d) mean colliding fraction along the lines, on the "
        "quick quality set (110 test conditions); *Table 1 test*: straight-line success on the "
        "330 test queries (collision-free in brackets; both ends reached). Minutes and steps/s "
        "are wall clock on the machine named in the note, with whatever else ran beside. "
        "*train / held-out / drop / K = 16*: Table 1 on the training and the held-out "
        "conditions, the wrong-condition drop in points (the paper: 18.5) and the test queries "
        "with a densely free one among the first 16 candidates (`curves@<variant>`); – where "
        "the row predates them (its note may give them).",
        "",
        "| experiment | params (diff to its baseline commit) | steps | minutes | steps/s | (a) % | "
        "(b) cm / < 5 cm % | (c) % | (d) | Table 1 test % (free) | reached % | "
        "train / held-out % · drop · K = 16 dense % | note |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        t1 = f"{_f(r['test_success_pct'])} ({_f(r['test_collision_free_pct'])})"
        more = (
            f"{_f(r.get('train_success_pct'))} / {_f(r.get('heldout_success_pct'))} · "
            f"{_f(r.get('wrong_condition_drop'))} · {_f(r.get('k16_dense_pct'))}"
        )
        out.append(
            f"| {r['name']} (`{(r['baseline'] or '')[:7]}`"
            f"{', train@' + r['variant'] if r.get('variant') else ''}) | "
            f"{_diff_text(r['params'])} | "
            f"{r['steps']} | {_f(r['minutes'])} | {_f(r['steps_per_second'], '.2f')} | "
            f"{_f(r['a_generated_any_pct'])} | {_f(r['b_median_cm'])} / "
            f"{_f(r['b_under_5cm_pct'])} | {_f(r['c_success_pct'])} | "
            f"{_f(r['d_line_colliding'], '.3f')} | {t1} | {_f(r['test_reached_pct'])} | "
            f"{more} | {r.get('note', '')} |"
        )
    if not rows:
        out.append("| (none yet) | | | | | | | | | | | | |")
    curved = sorted((r for r in rows if r.get("curve")), key=lambda r: (r["curve"], r["steps"]))
    out += [
        "",
        "## The scaling curve",
        "",
        "The trunks' configuration (E04) at growing step counts: rows of the earlier runner "
        "below and every registry row whose only params change is `train.steps`; and the "
        "configurations of the registry rows marked with a `curve` label: "
        + ("; ".join(f"{r['curve']}: {r['name']} ({r['steps']} steps)" for r in curved) or "none")
        + ".",
        "",
    ]
    if figure is not None:
        out += [f"![scaling](figures/{figure.name})", ""]
    out += [
        "## Earlier runner (issue 3 and issue 11 text; not rerunnable from here)",
        "",
        "Measured by hand-written runners before this harness existed; E00–E11 at 1,500–1,800 "
        "steps, two runs at a time on this machine. Kept so the table of what was tried is "
        "whole.",
        "",
        "| # | configuration | steps | minutes | (a) % | (b) cm / < 5 cm % | (c) % | (d) | "
        "Table 1 test % (free) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, conf, steps, minutes, a, b, b5, c, d, t1 in EARLIER:
        t1s = f"{t1[0]:.1f} ({t1[1]:.1f})" if t1 else "–"
        out.append(
            f"| {name} | {conf} | {steps} | {_f(minutes)} | {a:.1f} | {b:.1f} / {b5:.0f} | "
            f"{c:.1f} | {d:.3f} | {t1s} |"
        )
    return "\n".join(out) + "\n"


def curve_points(rows: list[dict]) -> dict[str, list[tuple]]:
    """{label: [(steps, minutes, (c) %, (d), Table 1 test %), ...]} of the registry rows marked
    ``"curve": label`` (by hand, like the notes): one configuration at growing step counts."""
    out: dict[str, list[tuple]] = {}
    for r in rows:
        if r.get("curve") and r["c_success_pct"] is not None:
            out.setdefault(r["curve"], []).append(
                (r["steps"], r["minutes"], r["c_success_pct"], r["d_line_colliding"],
                 r["test_success_pct"])
            )  # fmt: skip
    return {k: sorted(v) for k, v in sorted(out.items())}


def scaling_points(rows: list[dict]) -> list[tuple[int, float | None, float, float, float | None]]:
    """(steps, minutes, (c) %, (d), Table 1 test %) of the E04 configuration at each step count:
    the earlier runner's full-length rows and registry rows that change only train.steps."""
    pts = [
        (steps, minutes, c, d, t1[0] if t1 else None)
        for name, _, steps, minutes, _, _, _, c, d, t1 in EARLIER
        if name in ("default", "E12", "32k")
    ]
    for r in rows:
        if set(r["params"]) <= {"train.steps"} and r["c_success_pct"] is not None:
            pts.append(
                (r["steps"], r["minutes"], r["c_success_pct"], r["d_line_colliding"],
                 r["test_success_pct"])
            )  # fmt: skip
    return sorted(pts)


def plot_scaling(rows: list[dict], path: Path) -> Path | None:
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = {"trunks (E04)": scaling_points(rows), **curve_points(rows)}
    if not any(curves.values()):
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.5))
    for ax, xi, label in ((axes[0], 0, "training steps"), (axes[1], 1, "wall time (min)")):
        ticks = set()
        for (name, series), colour in zip(
            curves.items(), "C0 C3 C2 C1 C4 C5".split(), strict=False
        ):
            sel = [p for p in series if p[xi] is not None]
            if not sel:
                continue
            xs = [p[xi] for p in sel]
            ticks.update(xs)
            ax.plot(
                xs,
                [p[2] for p in sel],
                "o-",
                color=colour,
                alpha=0.6,
                label=f"{name}: (c) quick straight-line success %",
            )
            ax.plot(
                xs,
                [p[4] if p[4] is not None else float("nan") for p in sel],
                "s-",
                color=colour,
                label=f"{name}: Table 1 test success %",
            )
            ax.plot(xs, [100 * p[3] for p in sel], "^--", color=colour, alpha=0.4,
                    label=f"{name}: (d) colliding along lines × 100")  # fmt: skip
        ax.axhline(40, color="grey", lw=0.8, ls=":", label="issue 11 target (40 %)")
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        if xi == 0:  # the step counts run; wall times as round minutes
            ax.set_xticks(sorted(ticks))
            ax.tick_params(axis="x", labelrotation=45)
        else:
            lo, hi = min(ticks), max(ticks)
            ax.set_xticks([m for m in (2, 5, 10, 20, 40, 80, 160, 320) if lo / 2 <= m <= hi * 2])
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle("Two configurations against training budget (2-core CPU)")
    fig.tight_layout(rect=(0, 0.17, 1, 1))
    return save_png(fig, path)


#: Output states of ``dvc status --json`` that mean the cache cannot give the file back.
MISSING = ("not in cache", "deleted")


def cache_gaps(status_all: dict, status_target: dict) -> list[str]:
    """Outputs a DVC experiment of the target cannot commit: those of stages outside the
    target's pipeline (``status_target``: ``dvc status --json --with-deps TARGET``; its stages
    are rerun by the experiment) that ``status_all`` (``dvc status --json``) reports as not in
    the cache or deleted, as ``"stage: path (state)"``. ``dvc exp run`` commits every stage's
    outputs at the end and fails there ("failed to load directory") when one is missing, e.g.
    in a fresh clone before its first ``make repro``."""
    gaps = []
    for stage, changes in status_all.items():
        if stage in status_target:
            continue
        for change in changes if isinstance(changes, list) else []:
            outs = change.get("changed outs") if isinstance(change, dict) else None
            for path, state in (outs or {}).items():
                if state in MISSING:
                    gaps.append(f"{stage}: {path} ({state})")
    return gaps


def check_cache(dvc: str = "dvc", target: str = "evaluate@full") -> None:
    """Raise ``InputError`` naming the outputs that would make an experiment of ``target`` fail
    at its commit, after the whole training (see ``cache_gaps``)."""
    from latentcgan.errors import InputError
    from latentcgan.experiments.parallel_train import dvc_status

    gaps = cache_gaps(dvc_status(dvc=dvc), dvc_status("--with-deps", target, dvc=dvc))
    if gaps:
        shown = "; ".join(gaps[:6]) + (f"; and {len(gaps) - 6} more" if len(gaps) > 6 else "")
        raise InputError(
            f"the DVC cache lacks {len(gaps)} output(s) of stages outside {target}'s pipeline "
            f"({shown}). `dvc exp run` commits every stage's outputs when it ends, so the "
            "experiment would train and then fail. Run `make repro` once in this clone first "
            "(a fresh clone has an empty cache)."
        )


def exp_show(dvc: str = "dvc") -> list[dict]:
    """``dvc exp show --json -A`` parsed (every commit's experiments)."""
    out = subprocess.run(
        [dvc, "exp", "show", "--json", "-A"], check=True, capture_output=True, text=True
    ).stdout
    return json.loads(out or "[]")


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(
        prog="python -m latentcgan.experiments.sweeps",
        description="Add the finished DVC experiments to reports/experiments.json and write "
        "reports/experiments.md and reports/figures/scaling.png.",
    )
    ap.add_argument("--dvc", default="dvc", help="dvc executable")
    ap.add_argument("--no-collect", action="store_true", help="only re-render from the registry")
    ap.add_argument(
        "--default-run",
        metavar="VARIANT",
        help="also add the workspace's make-repro run of this variant (its metrics files) as a "
        "row, named --name, baseline the current commit (HEAD)",
    )
    ap.add_argument("--name", help="the --default-run row's name (default: default-<variant>)")
    ap.add_argument(
        "--check-cache",
        action="store_true",
        help="only check that a DVC experiment of evaluate@VARIANT can commit its result (every "
        "other stage's outputs in the cache; `make experiment` runs this first) and exit",
    )
    ap.add_argument(
        "--variant",
        default="full",
        help="--check-cache: the variant the experiment trains (default full)",
    )
    args = ap.parse_args(argv)
    if args.check_cache:
        from latentcgan.errors import InputError

        target = f"evaluate@{args.variant}"
        try:
            check_cache(args.dvc, target)
        except InputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(f"the DVC cache holds every output an experiment of {target} commits")
        return 0
    registry = json.loads(REGISTRY.read_text()) if REGISTRY.is_file() else []
    if not args.no_collect:
        registry = merge(registry, parse_exp_show(exp_show(args.dvc)))
    if args.default_run:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], check=True, capture_output=True, text=True
        ).stdout.strip()
        name = args.name or f"default-{args.default_run}"
        registry = merge(registry, [default_run_row(args.default_run, name, head)])
    write_json(REGISTRY, registry)
    fig = plot_scaling(registry, FIGURE)
    write_text(REPORT, render(registry, fig))
    print(f"{len(registry)} experiments -> {REPORT}, {REGISTRY}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
