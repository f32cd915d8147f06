"""Issue 25: a profile's workspace .profiles/<name>/, a copy of the checkout with the profile
applied (the tiny pipeline test runs `make repro PROFILE=tiny` through it for real)."""

from __future__ import annotations

import subprocess

import pytest
import yaml

from latentcgan.errors import InputError
from latentcgan.experiments import profile_workspace as pw


def _checkout(root):
    files = {
        "params.yaml": "# comments stay\ntrain:\n  steps: 100\n  lr: 0.1\n",
        "profiles/tiny.yaml": "train:\n  steps: 2\n",
        "src/a.py": "A = 1\n",
        "src/gone.py": "B = 1\n",
        "models/full/model.pt": "shipped",
        "dvc.lock": "schema: '2.0'\nstages: {}\n",
        ".gitignore": "/.profiles/\n/data/\n",
        "data/big.npz": "ignored output",
    }
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    subprocess.run(["git", "init", "-q"], cwd=root, check=True)
    return root


def test_the_workspace_is_a_copy_with_the_profile_applied(tmp_path):
    root = _checkout(tmp_path / "repo")
    before = {p: (root / p).read_bytes() for p in ("params.yaml", "models/full/model.pt")}
    ws = pw.prepare("tiny", root)
    assert ws == root / ".profiles/tiny"
    params = yaml.safe_load((ws / "params.yaml").read_text())
    assert params == {"train": {"steps": 2, "lr": 0.1}}
    assert (ws / "src/a.py").read_text() == "A = 1\n"
    assert (ws / "models/full/model.pt").read_text() == "shipped"  # the starting point
    assert not (ws / "data").exists()  # ignored outputs are not copied
    assert (ws / ".git").is_dir() and str(root / ".dvc/cache") in (
        ws / ".dvc/config.local"
    ).read_text()
    assert {p: (root / p).read_bytes() for p in before} == before
    # the workspace's own run: its dvc.lock and the outputs it lists are its own from now on
    (ws / "dvc.lock").write_text(
        yaml.safe_dump({"stages": {"train": {"outs": [{"path": "models/full/model.pt"}]}}})
    )
    (ws / "models/full/model.pt").write_text("tiny")
    (root / "src/a.py").write_text("A = 2\n")
    (root / "src/gone.py").unlink()
    (root / "params.yaml").write_text("train:\n  steps: 100\n  lr: 0.2\n")
    pw.prepare("tiny", root)
    assert (ws / "src/a.py").read_text() == "A = 2\n"  # code follows the checkout
    assert not (ws / "src/gone.py").exists()
    assert (ws / "models/full/model.pt").read_text() == "tiny"  # results stay
    assert "models/full/model.pt" in (ws / "dvc.lock").read_text()
    assert yaml.safe_load((ws / "params.yaml").read_text())["train"] == {"steps": 2, "lr": 0.2}


def test_an_unknown_profile_names_the_known_ones(tmp_path, capsys):
    root = _checkout(tmp_path / "repo")
    with pytest.raises(InputError, match=r"PROFILE='huge': expected one of tiny \(profiles"):
        pw.prepare("huge", root)
    assert not (root / ".profiles").exists()
    with pytest.raises(InputError, match="no report yet"):
        pw.report_lines("tiny", root)


def test_the_repositorys_own_profiles_are_known():
    for name in ("tiny", "quick", "paper"):
        assert pw.profile_file(name, pw.Path(".")).is_file()
    assert pw.main(["prepare", "../etc"]) == 2
