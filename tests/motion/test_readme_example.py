"""The README's Python example (`latentcgan.Planner`) runs as written, on a tiny saved model."""

from __future__ import annotations

import re
from pathlib import Path

import torch

from latentcgan.config import ModelParams
from latentcgan.learning.models import build_model, save_model

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_planner_example_runs(tmp_path, monkeypatch, capsys):
    text = README.read_text()
    block = re.search(r"<!-- planner-example.*?-->\n```python\n(.*?)```", text, re.S).group(1)
    m = build_model(ModelParams(trunk=(8,) * 7, conv_channels=(1,) * 5, obs_width=8))
    (tmp_path / "models/full").mkdir(parents=True)
    save_model(tmp_path / "models/full/model.pt", m)
    monkeypatch.chdir(tmp_path)
    torch.set_num_threads(1)
    exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out
    status = r"(free|repaired|direct RRT-Connect after [^(]+)"  # the repair policy's reason
    assert re.match(status + r" \(\d+, 6\) [\d.]+ ms", out), out


def test_readme_criterion_example_runs(tmp_path, monkeypatch, capsys):
    """The user-criterion block (issue 22) runs after the planner block, in its namespace."""
    text = README.read_text()
    blocks = [
        re.search(rf"<!-- {name}.*?-->\n```python\n(.*?)```", text, re.S).group(1)
        for name in ("planner-example", "criterion-example")
    ]
    m = build_model(ModelParams(trunk=(8,) * 7, conv_channels=(1,) * 5, obs_width=8))
    (tmp_path / "models/full").mkdir(parents=True)
    save_model(tmp_path / "models/full/model.pt", m)
    monkeypatch.chdir(tmp_path)
    torch.set_num_threads(1)
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    out = capsys.readouterr().out.splitlines()[-1]
    found = re.match(r"criterion (\S+) -> (\S+) ", out)
    assert found and float(found[2]) <= float(found[1]), out
    assert namespace["result"].solved and namespace["result"].cost is not None
