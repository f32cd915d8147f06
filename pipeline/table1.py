"""DVC stage `table1`: reports/table1.md from metrics/evaluate/<variant>.json."""

import json
from pathlib import Path

from latentcgan.experiments.evaluation import table1_markdown
from latentcgan.files import write_text

if __name__ == "__main__":
    metrics = {
        p.stem: json.loads(p.read_text()) for p in sorted(Path("metrics/evaluate").glob("*.json"))
    }
    write_text("reports/table1.md", table1_markdown(metrics))
