"""``make plots``: the DVC plots as one self-contained HTML page that works with no network.

``dvc plots show`` writes ``dvc_plots/index.html`` whose Vega, Vega-Lite and Vega-Embed scripts
come from a CDN, so offline the page is blank. Its ``--html-template`` replaces the page around
the plots; a template without the ``{scripts}`` placeholder gets none of the CDN tags. This
module builds such a template with the three libraries inlined, from the JavaScript bundle that
the pinned ``vl-convert-python`` ships (no download), and runs ``dvc plots show`` with it.

The page shows every plot that ``dvc.yaml`` declares: the training curves of every variant
(DVCLive, ``logs/train/<variant>/plots/metrics``), the optimisation convergence
(``plots/optimize/convergence.json``) and the cost-growth data (``plots/timing/growth.json``).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

from latentcgan.errors import InputError
from latentcgan.files import write_text

#: Vega-Lite version bundled: DVC's plot templates are Vega-Lite v5 specifications.
VEGALITE_VERSION = "5.21"
OUT_DIR = Path("dvc_plots")
#: The globals DVC's plot divs call (``vegaEmbed('#id', spec)``).
EXPORTS = "window.vegaEmbed = vegaEmbed; window.vega = vega; window.vegaLite = vegaLite;"
#: Attributes through which a page would load something from elsewhere.
_LOADING_ATTRIBUTE = re.compile(
    r"""\b(?:src|href|data|poster|srcset)\s*=\s*["']?\s*([^"'\s>]+)""", re.I
)
_CSS_IMPORT = re.compile(r"""@import\s+(?:url\()?\s*["']?([^"')\s;]+)""", re.I)


def vega_bundle() -> str:
    """Vega, Vega-Lite and Vega-Embed as one classic script that defines the globals DVC uses."""
    import vl_convert

    return vl_convert.javascript_bundle(EXPORTS, vl_version=VEGALITE_VERSION)


def html_template(bundle: str | None = None) -> str:
    """A ``dvc plots show --html-template`` page with the libraries inlined (no ``{scripts}``)."""
    bundle = vega_bundle() if bundle is None else bundle
    if "</script" in bundle.lower():
        raise ValueError("the JavaScript bundle contains '</script', it cannot be inlined")
    for placeholder in ("{plot_divs}", "{scripts}", "{refresh_tag}"):
        if placeholder in bundle:
            raise ValueError(f"the JavaScript bundle contains DVC's placeholder {placeholder}")
    return "\n".join(
        [
            "<!DOCTYPE html>",
            "<html>",
            "<head>",
            '<meta charset="utf-8">',
            "<title>latentcgan: DVC plots</title>",
            "<!-- Vega, Vega-Lite, Vega-Embed inlined (vl-convert-python's bundle): no network -->",
            f"<script>\n{bundle}\n</script>",
            "<style>body { font-family: sans-serif; } table { border-spacing: 15px; }</style>",
            "</head>",
            "<body>",
            "<h1>latentcgan: DVC plots</h1>",
            "{plot_divs}",
            "</body>",
            "</html>",
            "",
        ]
    )


_SCRIPT = re.compile(r"(<script\b[^>]*>)(.*?)(</script\s*>)", re.I | re.S)
_DATA_URL_KEY = re.compile(r""""url"\s*:""")


def external_references(html: str) -> list[str]:
    """What a browser would fetch from elsewhere when it loads ``html``: ``src``/``href``-like
    attributes and CSS imports in the markup (inline script bodies left out) that do not point
    into the page itself (``#``, ``data:``, ``blob:``, ``javascript:``), and Vega data ``url``
    entries in the plot specifications (DVC inlines the values)."""
    bodies = [m.group(2) for m in _SCRIPT.finditer(html)]
    markup = _SCRIPT.sub(lambda m: m.group(1) + m.group(3), html)
    found = _LOADING_ATTRIBUTE.findall(markup) + _CSS_IMPORT.findall(markup)
    local = ("#", "data:", "blob:", "javascript:", "about:")
    leaks = [u for u in found if not u.lower().startswith(local)]
    specs = [b for b in bodies if "vegaEmbed(" in b and "window.vegaEmbed" not in b]
    leaks += [f"data url in spec {i}" for i, b in enumerate(specs) if _DATA_URL_KEY.search(b)]
    return leaks


def write_page(root: Path = Path("."), out: Path = OUT_DIR) -> Path:
    """Run ``dvc plots show`` in ``root`` with the inlined template; return the page's path."""
    root = Path(root)
    out = Path(out) if Path(out).is_absolute() else root / out
    template = out / "offline_template.html"
    write_text(template, html_template())
    dvc = Path(sys.executable).with_name("dvc")
    env = dict(os.environ, DVC_NO_ANALYTICS="1")
    done = subprocess.run(
        [str(dvc if dvc.exists() else "dvc"), "plots", "show", "--html-template", str(template)]
        + ["-o", str(out)],
        cwd=root,
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    if done.returncode != 0:
        raise InputError(f"dvc plots show in {root}: {done.stderr.strip() or done.stdout.strip()}")
    page = out / "index.html"
    if not page.is_file():  # dvc exits 0 when no plot could be loaded, and writes no page
        raise InputError(f"dvc plots show in {root} wrote no page: {done.stdout.strip()}")
    leaks = external_references(page.read_text(encoding="utf-8"))
    if leaks:
        raise RuntimeError(f"{page} would load {leaks[:3]}: not self-contained")
    return page


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--out", type=Path, default=OUT_DIR)
    args = parser.parse_args(argv)
    try:
        page = write_page(Path("."), args.out)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {page}: {page.stat().st_size / 1e6:.1f} MB, no external scripts")
    return 0


if __name__ == "__main__":
    sys.exit(main())
