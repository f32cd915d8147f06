"""DVC stage `report`: reports/REPORT.md and reports/figures/*.png from the metrics files."""

from latentcgan.experiments.report import write_report

if __name__ == "__main__":
    write_report()
