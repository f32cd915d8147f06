"""`make plots`: the DVC plots page has its Vega scripts inline and loads nothing from elsewhere."""

from __future__ import annotations

import json
import os
import subprocess

from conftest import BIN

from latentcgan.experiments import offline_plots

CDN_PAGE = """<html><head>
<script src="https://cdn.jsdelivr.net/npm/vega@5.20.2"></script>
<link rel="stylesheet" href="//example.org/x.css"><style>@import url("https://a.b/c.css");</style>
</head><body><div id="p"><script>var spec = {"data": {"url": "https://a.b/d.csv"}};
vegaEmbed('#p', spec);</script></div><a href="#top">top</a><img src="data:image/png;base64,AA">
</body></html>"""


def test_the_checker_finds_what_a_cdn_page_would_load():
    found = offline_plots.external_references(CDN_PAGE)
    assert "https://cdn.jsdelivr.net/npm/vega@5.20.2" in found
    assert "//example.org/x.css" in found and "https://a.b/c.css" in found
    assert "data url in spec 0" in found
    assert len(found) == 4  # the in-page anchor and the data: image are not loads


def test_plots_page_is_self_contained(tmp_path):
    env = dict(os.environ, DVC_NO_ANALYTICS="1")
    subprocess.run([str(BIN / "dvc"), "init", "-q", "--no-scm"], cwd=tmp_path, check=True, env=env)
    (tmp_path / "plots").mkdir()
    rows = [{"iteration": i, "relative_cost": 1.0 / (1 + i)} for i in range(5)]
    (tmp_path / "plots" / "convergence.json").write_text(json.dumps(rows))
    (tmp_path / "dvc.yaml").write_text(
        "plots:\n  - plots/convergence.json:\n      x: iteration\n      y: relative_cost\n"
    )
    page = offline_plots.write_page(tmp_path)
    html = page.read_text(encoding="utf-8")
    assert offline_plots.external_references(html) == []
    assert "cdn.jsdelivr" not in html and "<script src" not in html.lower()
    assert "window.vegaEmbed" in html  # the libraries are inlined ...
    assert "vegaEmbed('#" in html and "relative_cost" in html  # ... and the plot is on the page
