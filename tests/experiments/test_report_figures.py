"""The report's scene figure: a MuJoCo render beside the depth image, or a title saying why not."""

from __future__ import annotations

import numpy as np

from latentcgan.experiments import report


def _capture(monkeypatch):
    figures = []
    monkeypatch.setattr(report, "_save", lambda fig, path: figures.append(fig) or path)
    return figures


def test_scene_figure_shows_the_render(monkeypatch, tmp_path):
    figures = _capture(monkeypatch)
    report.scene_figure(tmp_path / "scene.png")
    left = figures[0].axes[0]
    assert "MuJoCo" in left.get_title()
    pixels = np.asarray(left.get_images()[0].get_array())
    assert pixels.ndim == 3 and pixels.std() > 8  # a picture, not a blank panel


def test_scene_figure_without_renderer_says_so(monkeypatch, tmp_path):
    figures = _capture(monkeypatch)
    report.scene_figure(tmp_path / "scene.png", backends=())
    left = figures[0].axes[0]
    assert left.get_title().startswith("no MuJoCo render")
    assert not left.get_images()


def test_viewer_section_shows_the_screenshots_that_exist(tmp_path):
    assert "make screenshots" in report.viewer_section(tmp_path)
    (tmp_path / "rerun_episode.png").write_bytes(b"\x89PNG")
    text = report.viewer_section(tmp_path)
    assert "![rerun_episode.png](figures/rerun_episode.png)" in text
    assert "rerun_export.png" not in text
