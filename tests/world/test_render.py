"""The off-screen scene render (EGL, else OSMesa) draws the robot and shelf, not a blank frame."""

from __future__ import annotations

import numpy as np

from latentcgan.world.render import BACKENDS, SHOW_POSTURE, is_blank, render_scene


def test_render_is_not_blank_and_shows_the_shelf():
    render = render_scene((0.65, 0.0, 0.55), SHOW_POSTURE, height=60, width=80)
    assert render.image is not None, render.error  # `make install` installs Mesa's EGL
    assert render.backend in BACKENDS
    assert render.image.shape == (60, 80, 3) and render.image.dtype == np.uint8
    assert not is_blank(render.image)
    # the shelf is brown (red > blue) and covers a good part of the view
    r, b = render.image[..., 0].astype(int), render.image[..., 2].astype(int)
    assert ((r - b) > 40).mean() > 0.05


def test_moving_the_shelf_changes_the_picture():
    a = render_scene((0.65, 0.0, 0.55), SHOW_POSTURE, height=60, width=80).image
    b = render_scene((0.65, 0.4, 0.55), SHOW_POSTURE, height=60, width=80).image
    assert a is not None and b is not None
    assert np.abs(a.astype(int) - b.astype(int)).mean() > 5


def test_no_backend_says_why_instead_of_a_picture():
    render = render_scene((0.65, 0.0, 0.55), backends=())
    assert render.image is None and render.backend is None
    assert is_blank(np.zeros((4, 4, 3)))
