"""DVC stage `table1`: reports/table1.md from metrics/evaluate/<variant>.json."""

import json
from pathlib import Path

from latentcgan.experiments.evaluation import VARIANTS, table1_markdown
from latentcgan.files import write_text

if __name__ == "__main__":
    metrics = {
        v: json.loads(Path(f"metrics/evaluate/{v}.json").read_text())
        for v in VARIANTS
        if Path(f"metrics/evaluate/{v}.json").is_file()
    }
    write_text("reports/table1.md", table1_markdown(metrics))
