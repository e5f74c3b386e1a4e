"""``python -m cg.report [--out reports]``: rebuild the Markdown reports from MLflow alone."""
from __future__ import annotations

import argparse
import os
from importlib import resources
from pathlib import Path

import yaml

from cg.report import baselines, images, unseen
from cg.report.runs import load_runs

PAGES = {"baselines.md": baselines.build, "unseen.md": unseen.build, "images.md": images.build}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m cg.report", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("reports"))
    parser.add_argument("--tracking-uri", default=os.environ.get("MLFLOW_TRACKING_URI", "sqlite:///mlflow.db"))
    parser.add_argument("--experiment", default="clipgraphs")
    args = parser.parse_args(argv)
    paper = yaml.safe_load(resources.files("cg.report").joinpath("paper.yaml").read_text())
    runs = load_runs(args.tracking_uri, args.experiment)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, build in PAGES.items():
        (args.out / name).write_text(build(runs, paper))
        print(f"wrote {args.out / name}")


if __name__ == "__main__":
    main()
