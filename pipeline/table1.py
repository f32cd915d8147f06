"""DVC stage `table1`: reports/table1.md from metrics/evaluate/<variant>.json."""

import json
from pathlib import Path

from latentcgan.evaluate import VARIANTS
from latentcgan.files import write_text
from latentcgan.table1 import table1_markdown

if __name__ == "__main__":
    metrics = {
        v: json.loads(Path(f"metrics/evaluate/{v}.json").read_text())
        for v in VARIANTS
        if Path(f"metrics/evaluate/{v}.json").is_file()
    }
    write_text("reports/table1.md", table1_markdown(metrics))
