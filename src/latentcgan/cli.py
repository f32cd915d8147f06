"""The ``latentcgan`` command: look at conditions, check postures, plan and export trajectories.

Every subcommand turns bad input into one line ``error: ...`` on stderr and exit code 2, and
writes its output files atomically (nothing is left behind on failure).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from latentcgan import __version__
from latentcgan.errors import InputError


def parse_posture(text: str, what: str = "posture") -> np.ndarray:
    """Parse ``"q1,...,q6"`` (radians) into a validated (6,) array."""
    from latentcgan.scene import validate_postures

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
    from latentcgan.scene import validate_postures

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
    from latentcgan.scene import Condition, Scene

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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="latentcgan",
        description=(
            "Collision-free UR5e planning in the latent space of a conditional GAN, "
            "for a shelf placed at condition (x, y, h)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"latentcgan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_check(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
