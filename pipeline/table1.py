"""DVC stage `table1`: reports/table1.md from metrics/evaluate/<variant>.json and, when present,
metrics/curves/<name>.json (the Test K columns and the joint-space row)."""

import json
from pathlib import Path

from latentcgan.experiments.evaluation import table1_markdown
from latentcgan.files import write_text


def load_folder(folder: str) -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text()) for p in sorted(Path(folder).glob("*.json"))}


if __name__ == "__main__":
    metrics = load_folder("metrics/evaluate")
    write_text("reports/table1.md", table1_markdown(metrics, load_folder("metrics/curves")))
