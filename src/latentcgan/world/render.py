"""Off-screen colour renders of the scene: MuJoCo's ``Renderer`` on EGL, or OSMesa without EGL.

MuJoCo picks its OpenGL back-end once, when ``mujoco`` is first imported (``MUJOCO_GL``), and by
the time anyone wants a picture :mod:`latentcgan.world.scene` has long imported it; with no
display, the default back-end (GLFW) cannot open a context and every render fails. So
:func:`render_scene` renders in this process only when its ``mujoco`` already has an off-screen
back-end, and otherwise in a child interpreter that sets ``MUJOCO_GL`` before its first import,
EGL first, OSMesa second. EGL and the software rasteriser come from Debian's ``libegl1``,
``libegl-mesa0`` and ``libgl1-mesa-dri`` (OSMesa: ``libosmesa6``); ``make install`` installs them.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

#: Off-screen back-ends tried in order (values of ``MUJOCO_GL``).
BACKENDS = ("egl", "osmesa")
#: A collision-free posture (7 cm clearance at the shelf in the figure) reaching into the shelf.
SHOW_POSTURE = (0.05, -1.28, 1.21, -1.86, -1.57, 0.0)
#: Seconds a child render may take (model compile, context, one frame).
CHILD_TIMEOUT_S = 120


@dataclass(frozen=True)
class View:
    """A free camera looking at ``lookat`` from ``distance`` m, azimuth / elevation in degrees."""

    lookat: tuple[float, float, float] = (0.4, 0.0, 0.55)
    distance: float = 2.4
    azimuth: float = 35.0
    elevation: float = -22.0


@dataclass(frozen=True)
class Render:
    """A render's pixels, or why there are none."""

    image: np.ndarray | None
    """(height, width, 3) uint8 RGB, or None when no back-end could render."""
    backend: str | None
    """The ``MUJOCO_GL`` back-end that rendered it."""
    error: str = ""
    """One line per back-end tried, when ``image`` is None."""


def _backend_here() -> str | None:
    """The off-screen back-end this process's ``mujoco`` uses, or None."""
    import mujoco

    module = getattr(getattr(mujoco, "GLContext", None), "__module__", "")
    name = module.rsplit(".", 1)[-1]
    return name if name in BACKENDS else None


def _render_here(
    condition: tuple[float, float, float], theta, height: int, width: int, view: View
) -> np.ndarray:
    import mujoco

    from latentcgan.world.scene import ENV_GROUP, SHELF_GROUP, Condition, Scene

    scene = Scene(Condition(*condition))
    m, d = scene.model, scene.data
    d.qpos[scene.joint_qpos] = np.asarray(theta, dtype=float)
    mujoco.mj_forward(m, d)
    m.vis.headlight.ambient[:] = 0.35
    m.vis.headlight.diffuse[:] = 0.5
    m.vis.global_.offwidth = max(m.vis.global_.offwidth, width)
    m.vis.global_.offheight = max(m.vis.global_.offheight, height)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = view.lookat
    cam.distance, cam.azimuth, cam.elevation = view.distance, view.azimuth, view.elevation
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[[ENV_GROUP, SHELF_GROUP, 2]] = 1  # floor/pedestal, shelf, robot visual meshes
    with mujoco.Renderer(m, height, width) as renderer:
        renderer.update_scene(d, cam, opt)
        return renderer.render().copy()


def _package_root() -> str:
    import latentcgan

    return str(Path(latentcgan.__file__).resolve().parents[1])


def render_scene(
    condition: tuple[float, float, float],
    theta=SHOW_POSTURE,
    *,
    height: int = 480,
    width: int = 640,
    view: View = View(),
    backends: tuple[str, ...] = BACKENDS,
) -> Render:
    """Render the robot at ``theta`` (radians) with the shelf at ``condition`` (x, y, h)."""
    condition = tuple(float(v) for v in condition)
    theta = [float(v) for v in theta]
    here = _backend_here()
    if here in backends:
        try:
            return Render(_render_here(condition, theta, height, width, view), here)
        except Exception as exc:  # noqa: BLE001 - a broken context: try the child back-ends
            errors = [f"{here} (in process): {type(exc).__name__}: {exc}"]
    else:
        errors = []
    with tempfile.TemporaryDirectory() as tmp:
        return _render_in_child(condition, theta, height, width, view, backends, errors, tmp)


def _render_in_child(condition, theta, height, width, view, backends, errors, tmp) -> Render:
    out = Path(tmp) / "image.npy"
    request = json.dumps(
        {"condition": condition, "theta": theta, "height": height, "width": width, "out": str(out)}
        | asdict(view)
    )
    for backend in backends:
        env = dict(os.environ, MUJOCO_GL=backend)
        env.pop("PYOPENGL_PLATFORM", None)  # mujoco.egl / mujoco.osmesa set their own
        env["PYTHONPATH"] = os.pathsep.join([_package_root(), env.get("PYTHONPATH", "")])
        try:
            done = subprocess.run(
                [sys.executable, "-m", "latentcgan.world.render"],
                input=request.encode(),
                capture_output=True,
                env=env,
                timeout=CHILD_TIMEOUT_S,
                check=False,
            )
        except subprocess.TimeoutExpired:
            errors.append(f"{backend}: no image within {CHILD_TIMEOUT_S} s")
            continue
        if done.returncode == 0 and out.is_file():
            return Render(np.load(out), backend)
        tail = done.stderr.decode(errors="replace").strip().splitlines()
        errors.append(f"{backend}: {tail[-1] if tail else f'exit {done.returncode}'}")
    return Render(None, None, "\n".join(errors))


def is_blank(image: np.ndarray, min_std: float = 8.0) -> bool:
    """True when an image is one flat colour (a failed render reads back as uniform pixels)."""
    return float(np.asarray(image, dtype=float).std()) < min_std


def _child() -> None:
    """Child side of :func:`render_scene`: a JSON request on stdin, the image as ``.npy`` at
    the request's ``out``."""
    request = json.loads(sys.stdin.read())
    if _backend_here() is None:
        sys.exit(f"MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} gave no off-screen OpenGL context")
    view = View(
        tuple(request["lookat"]), request["distance"], request["azimuth"], request["elevation"]
    )
    image = _render_here(
        tuple(request["condition"]), request["theta"], request["height"], request["width"], view
    )
    np.save(request["out"], image)


if __name__ == "__main__":
    _child()
