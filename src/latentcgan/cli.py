"""The ``latentcgan`` command: look at conditions, check postures, plan and export trajectories.

Every subcommand turns bad input into one line ``error: ...`` on stderr and exit code 2, and
writes its output files atomically (nothing is left behind on failure).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from latentcgan import __version__
from latentcgan.errors import InputError


def parse_posture(text: str, what: str = "posture") -> np.ndarray:
    """Parse ``"q1,...,q6"`` (radians) into a validated (6,) array."""
    from latentcgan.world.scene import validate_postures

    parts = [p for p in text.replace(" ", "").split(",") if p != ""]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InputError(
            f"{what} {text!r}: expected six comma-separated angles in radians"
        ) from None
    if len(values) != 6:
        raise InputError(f"{what} {text!r}: expected 6 joint angles, got {len(values)}")
    return validate_postures(np.array(values), what)[0]


def read_postures(path: str) -> np.ndarray:
    """Read an N x 6 array of postures (radians) from ``.npy`` or ``.csv``; validate it."""
    from latentcgan.world.scene import validate_postures

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{path}: no such file")
    try:
        if p.suffix == ".npy":
            arr = np.load(p, allow_pickle=False)
        elif p.suffix == ".csv":
            arr = np.loadtxt(p, delimiter=",", ndmin=2, comments="#")
        else:
            raise InputError(f"{path}: expected a .npy or .csv file of N x 6 radians")
    except InputError:
        raise
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: unreadable ({exc})") from None
    return validate_postures(np.atleast_2d(arr), f"{path}: posture")


# ------------------------------------------------------------------------------------ check
def _add_check(sub) -> None:
    p = sub.add_parser(
        "check",
        help="collision kinds and clearance of postures for a shelf condition",
        description=(
            "Check postures against the scene of one shelf condition: self, environment "
            "(floor/pedestal) and shelf collisions, and the signed clearance to the shelf "
            "(saturated at 0.15 m). Give --posture for one posture or --postures FILE for many."
        ),
    )
    p.add_argument("--condition", required=True, metavar="X,Y,H", help="shelf x, y, h in metres")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--posture", metavar="Q1,...,Q6", help="one posture, radians")
    g.add_argument("--postures", metavar="FILE", help=".npy or .csv file, N x 6 radians")
    p.add_argument("--json", action="store_true", help="print one JSON document instead of a table")
    p.set_defaults(func=_cmd_check)


def _cmd_check(args) -> int:
    from latentcgan.world.scene import Condition, Scene

    condition = Condition.parse(args.condition)
    thetas = parse_posture(args.posture)[None] if args.posture else read_postures(args.postures)
    scene = Scene(condition)
    r = scene.check(thetas)
    flange = scene.flange_position(thetas)
    rows = []
    for i in range(len(thetas)):
        kinds = [
            k
            for k, flag in (
                ("self", r.self_collision[i]),
                ("env", r.env_collision[i]),
                ("shelf", r.shelf_collision[i]),
            )
            if flag
        ]
        rows.append(
            {
                "index": i,
                "posture": thetas[i].tolist(),
                "collision": bool(kinds),
                "kinds": kinds,
                "clearance_m": float(r.clearance[i]),
                "env_clearance_m": float(r.env_clearance[i]),
                "flange_m": flange[i].tolist(),
            }
        )
    if args.json:
        doc = {"condition": [condition.x, condition.y, condition.h], "postures": rows}
        print(json.dumps(doc, indent=2))
    else:
        print(f"condition x={condition.x:.3f} y={condition.y:.3f} h={condition.h:.3f} m")
        print(f"{'#':>4}  {'collision':<16} {'clearance[m]':>12}  flange xyz [m]")
        for row in rows:
            kinds = ",".join(row["kinds"]) or "free"
            xyz = " ".join(f"{v:+.3f}" for v in row["flange_m"])
            print(f"{row['index']:>4}  {kinds:<16} {row['clearance_m']:>12.4f}  {xyz}")
    return 0


# ------------------------------------------------------------------------------------ plan
def _output_path(text: str, suffix: str, what: str) -> Path:
    """An output path with the expected suffix whose folder can be created."""
    path = Path(text)
    if path.suffix.lower() != suffix:
        raise InputError(f"{what} {text!r}: expected a file name ending in {suffix}")
    if path.is_dir():
        raise InputError(f"{what} {text!r}: is a directory, expected a file name")
    folder = path.absolute().parent
    while not folder.exists():  # the first existing ancestor must be a writable folder
        folder = folder.parent
    if not folder.is_dir():
        raise InputError(f"{what} {text!r}: cannot write there, {str(folder)!r} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{what} {text!r}: cannot write there, {str(folder)!r} is not writable")
    return path


def _model_file(text: str | Path) -> Path:
    """``--model``: a folder holding model.pt (models/<variant>) or the checkpoint itself."""
    path = Path(text)
    return path / "model.pt" if path.is_dir() or path.suffix != ".pt" else path


def _plan_model(text: str | None, checkout: Path | None) -> Path:
    """The checkpoint ``latentcgan plan`` loads: ``--model``, else models/<plan.variant> of the
    checkout here; a missing one is one line naming ``--model`` and the shipped weights."""
    from latentcgan.config import default_model, shipped_models

    path = _model_file(text if text is not None else default_model(checkout))
    if path.is_file():
        return path
    models = shipped_models()
    where = f"the shipped weights are in {models}/<variant>" if models else "see README"
    if text is None:
        raise InputError(
            f"{path}: no such model (plan.variant of {checkout / 'params.yaml'}); pass --model "
            f"DIR or train it (dvc repro train@{path.parent.name}); {where}"
        )
    raise InputError(
        f"--model {text!r}: no such model (expected a models/<variant> folder or its "
        f"model.pt); {where}"
    )


def _add_plan(sub) -> None:
    p = sub.add_parser(
        "plan",
        help="plan a collision-free, timed UR5e trajectory for one query -> MCAP (+ .rrd)",
        description=(
            "Answer one planning query for a shelf condition: latent-space planning with the "
            "trained model (straight line or an optimised objective) repaired by CAG, or OMPL "
            "RRT-Connect alone; then TOPP-RA timing under the UR5e limits (pi rad/s, 5 rad/s^2), "
            "sampled at 500 Hz and re-checked for collisions. Writes an MCAP file that Foxglove "
            "and Rerun open, and optionally a Rerun recording. Angles in radians."
        ),
    )
    p.add_argument("--condition", required=True, metavar="X,Y,H", help="shelf x, y, h in metres")
    p.add_argument("--start", required=True, metavar="Q1,...,Q6", help="start posture, radians")
    p.add_argument("--goal", required=True, metavar="Q1,...,Q6", help="goal posture, radians")
    p.add_argument(
        "--objective",
        default="none",
        metavar="OBJ",
        help="none (straight latent line), velocity, acceleration, jerk, mix or length "
        "(latent planner)",
    )
    p.add_argument("--planner", default="latent", metavar="NAME", help="latent or rrtconnect")
    p.add_argument(
        "--model",
        default=None,
        metavar="DIR",
        help="model folder or .pt (latent; default: models/<plan.variant> of the checkout "
        "here; needed outside a checkout)",
    )
    p.add_argument("--out", required=True, metavar="FILE.mcap", help="MCAP file to write")
    p.add_argument("--rrd", metavar="FILE.rrd", help="also write a Rerun recording")
    p.add_argument(
        "--iterations",
        type=int,
        metavar="N",
        help="optimiser iterations (objective; plan.optimize_iterations, or plan.iterations "
        "for the paper's form)",
    )
    p.add_argument("--seed", type=int, help="OMPL seed (RRT-Connect, CAG; plan.seed)")
    p.add_argument("--timeout", type=float, metavar="S", help="planner time cap (plan.timeout_s)")
    p.add_argument(
        "--candidates",
        type=int,
        metavar="K",
        help="candidate latent curves per query (plan.candidates; 1 = the straight line "
        "alone; latent planner)",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        metavar="N",
        help="torch intra-op threads (default 1: the networks are small, and more threads "
        "only wait for each other, ~30x slower on a loaded 2-core machine)",
    )
    p.add_argument(
        "--clearance",
        type=float,
        default=None,
        metavar="M",
        help="margin (m) every sample keeps to shelf, floor and pedestal (trajectory.clearance)",
    )
    p.set_defaults(func=_cmd_plan)
    p.epilog = (
        "Defaults of the planning and timing flags: the plan and trajectory sections of the "
        "params.yaml of the latentcgan checkout the command runs in (outside one: the code's "
        "defaults, the paper's values)."
    )


def _cmd_plan(args) -> int:
    import dataclasses
    import hashlib

    from latentcgan.config import find_checkout, planning_params
    from latentcgan.motion.solve import (
        OBJECTIVES,
        PLANNERS,
        PlanningError,
        check_query,
        solve_query,
    )
    from latentcgan.motion.trajectory import TrajectoryError
    from latentcgan.recording.solution_files import write_solution_files
    from latentcgan.recording.trajectory_mcap import ExportInfo, export_bytes
    from latentcgan.world.scene import Condition, Scene

    condition = Condition.parse(args.condition)
    start = parse_posture(args.start, "start")
    goal = parse_posture(args.goal, "goal")
    if args.planner not in PLANNERS:
        raise InputError(f"--planner {args.planner!r}: expected one of {', '.join(PLANNERS)}")
    if args.objective not in OBJECTIVES:
        raise InputError(f"--objective {args.objective!r}: expected one of {', '.join(OBJECTIVES)}")
    if args.planner == "rrtconnect" and args.objective != "none":
        raise InputError(f"--objective {args.objective}: needs --planner latent")
    if args.timeout is not None and not (np.isfinite(args.timeout) and args.timeout > 0):
        raise InputError(f"--timeout {args.timeout}: expected a positive number of seconds")
    if args.iterations is not None and args.iterations < 0:
        raise InputError(f"--iterations {args.iterations}: expected >= 0")
    if args.candidates is not None and args.candidates < 1:
        raise InputError(f"--candidates {args.candidates}: expected >= 1")
    if args.threads < 1:
        raise InputError(f"--threads {args.threads}: expected >= 1")
    if args.clearance is not None and not (
        np.isfinite(args.clearance) and 0 <= args.clearance < 0.15
    ):
        raise InputError(f"--clearance {args.clearance}: expected a distance in [0, 0.15) m")
    # one source of parameters: params.yaml of the checkout here (else the defaults), flags on top
    checkout = find_checkout()
    plan_params, traj_params = planning_params(checkout)
    flags = {"timeout_s": args.timeout, "seed": args.seed, "iterations": args.iterations}
    flags["candidates"] = args.candidates
    flags["optimize_iterations"] = args.iterations  # the basis form's, beside the paper's
    params = dataclasses.replace(plan_params, **{k: v for k, v in flags.items() if v is not None})
    if args.clearance is not None:
        traj_params = dataclasses.replace(traj_params, clearance=float(args.clearance))
    out = _output_path(args.out, ".mcap", "--out")
    rrd = _output_path(args.rrd, ".rrd", "--rrd") if args.rrd else None
    model = None
    if args.planner == "latent":
        from latentcgan.learning.models import load_model

        model = load_model(_plan_model(args.model, checkout))
    scene = Scene(condition)
    start, goal = check_query(scene, start, goal, traj_params.clearance)
    depth = scene.depth_image()
    planner, cold = None, None
    if model is not None:  # load and warm once, before the clock (first torch calls are slow)
        import torch

        from latentcgan.motion.planner import Planner

        torch.set_num_threads(args.threads)
        planner = Planner(model, params, scene)
        planner.set_condition(depth=depth)
        cold = planner.propose(start, goal).seconds
        if args.objective != "none":  # torch's one-time cost of a first optimiser step
            from latentcgan.planning.path_optimizer import warm_up

            warm_up()
            # and of the first gradient through G: cold, it alone overran the optimiser's
            # budget (no iteration within 0.05 s; issue 23, session 16)
            planner.plan(start, goal, objective=args.objective)
    from latentcgan.planning.repair import warm_up_ompl

    warm_up_ompl()
    try:
        solution = solve_query(
            scene,
            start,
            goal,
            args.planner,
            args.objective,
            model,
            depth,
            params,
            traj_params,
            latent_planner=planner,
        )
        info = ExportInfo(args.planner, args.objective, solution.extra)
        data = export_bytes(scene, solution.trajectory, info, traj_params)
    except (PlanningError, TrajectoryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    key = f"{args.condition}|{args.start}|{args.goal}|{args.planner}|{args.objective}"
    recording_id = "plan-" + hashlib.sha256(key.encode()).hexdigest()[:16]
    write_solution_files(out, data, scene, solution, depth, rrd, recording_id)
    print(
        f"query: condition {condition.x:g},{condition.y:g},{condition.h:g}, planner "
        f"{args.planner}, objective {args.objective}"
    )
    print(solution.summary())
    source = f"{checkout / 'params.yaml'}" if checkout else "the defaults (no checkout here)"
    print(f"params:          plan and trajectory from {source}")
    if cold is not None:
        print(
            f"first call:      {sum(cold.values()) * 1e3:.1f} ms for E, G and the check (cold, "
            "before the clock; the planning time above is warm)"
        )
    print(f"wrote {out}" + (f" and {rrd}" if rrd else ""))
    return 0


# ------------------------------------------------------------------------------------ show
#: Default posture of ``show``: upright, clear of the shelf (UR's "home" with the wrist down).
SHOW_POSTURE = "0,-1.5707963,0,-1.5707963,0,0"


def _add_show(sub) -> None:
    p = sub.add_parser(
        "show",
        help="write a Rerun recording of a shelf condition (robot, shelf, depth image)",
        description=(
            "Write a Rerun recording (.rrd) of the scene for one shelf condition: the UR5e's "
            "meshes at a posture, the shelf, and the 60 x 80 depth image the networks see. "
            "Open it with `rerun FILE.rrd`."
        ),
    )
    p.add_argument("--condition", required=True, metavar="X,Y,H", help="shelf x, y, h in metres")
    p.add_argument(
        "--posture", default=SHOW_POSTURE, metavar="Q1,...,Q6", help="radians (default: upright)"
    )
    p.add_argument("--out", required=True, metavar="FILE.rrd", help="Rerun recording to write")
    p.set_defaults(func=_cmd_show)


def _cmd_show(args) -> int:
    from latentcgan.recording.rerun_recordings import record_scene
    from latentcgan.world.scene import Condition, Scene

    condition = Condition.parse(args.condition)
    theta = parse_posture(args.posture)
    out = _output_path(args.out, ".rrd", "--out")
    scene = Scene(condition)
    key = f"show|{condition.x:g},{condition.y:g},{condition.h:g}|{args.posture}"
    import hashlib

    record_scene(
        out,
        scene,
        theta,
        scene.depth_image(),
        "show-" + hashlib.sha256(key.encode()).hexdigest()[:16],
    )
    r = scene.check(theta)
    kinds = [
        k
        for k, f in (
            ("self", r.self_collision),
            ("env", r.env_collision),
            ("shelf", r.shelf_collision),
        )
        if f
    ]
    state = (
        f"collides ({', '.join(kinds)})" if kinds else f"free, clearance {float(r.clearance):.3f} m"
    )
    print(
        f"wrote {out}: condition {condition.x:g},{condition.y:g},{condition.h:g}, posture {state}"
    )
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with the CLI's one-line errors: ``error: ...`` on stderr, exit code 2."""

    def error(self, message: str):
        self.exit(2, f"error: {self.prog}: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="latentcgan",
        description=(
            "Collision-free UR5e planning in the latent space of a conditional GAN, "
            "for a shelf placed at condition (x, y, h)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"latentcgan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_check(sub)
    _add_plan(sub)
    _add_show(sub)
    return parser


def _join_negative_values(argv: list[str]) -> list[str]:
    """``--goal -0.9,1.2,...`` -> ``--goal=-0.9,1.2,...``: argparse would take a value that
    starts with ``-`` and is not a plain number for an option; angle lists often do."""
    out: list[str] = []
    for tok in argv:
        prev = out[-1] if out else ""
        if (
            len(tok) > 1
            and tok[0] == "-"
            and (tok[1].isdigit() or tok[1] == ".")
            and prev.startswith("--")
            and "=" not in prev
        ):
            out[-1] = f"{prev}={tok}"
        else:
            out.append(tok)
    return out


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(_join_negative_values(argv))
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
