"""``python -m cg.report [--out reports]``: rebuild the Markdown reports (and sweep figures) from MLflow alone."""
from __future__ import annotations

import argparse
import os
from importlib import resources
from pathlib import Path

import yaml

from cg.report import ablations, baselines, comparison, images, index, significance, sweeps, unseen
from cg.report.defaults import paper_defaults
from cg.report.page import Inputs, Page, render
from cg.report.runs import ParentRun, load_runs, parent_runs, split_sweeps

BUILDERS = (baselines.build, images.build, comparison.build, unseen.build, ablations.build, sweeps.build,
            significance.build)


def inputs(tracking_uri: str, experiment: str) -> Inputs:
    runs = load_runs(tracking_uri, experiment)
    plain, trials = split_sweeps(runs)
    paper = yaml.safe_load(resources.files("cg.report").joinpath("paper.yaml").read_text())
    return Inputs(plain, trials, parent_runs(runs), paper, paper_defaults())


def write(out: Path, pages: list[Page], parents: dict[str, ParentRun]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    figures = {name: data for page in pages for name, data in page.figures.items()}
    for stale in sorted(out.glob("sweep_*.png")):  # a figure of a study no longer in the store would mislead
        if stale.name not in figures:
            stale.unlink()
    for name, data in sorted(figures.items()):
        (out / name).write_bytes(data)
    for page in pages:
        (out / page.name).write_text(render(page, parents))
        print(f"wrote {out / page.name}")
    (out / "README.md").write_text(index.build(pages))
    print(f"wrote {out / 'README.md'}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m cg.report", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("reports"))
    parser.add_argument("--tracking-uri", default=os.environ.get("MLFLOW_TRACKING_URI", "sqlite:///mlflow.db"))
    parser.add_argument("--experiment", default="clipgraphs")
    args = parser.parse_args(argv)
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")  # one bar per artifact read drowns the output
    given = inputs(args.tracking_uri, args.experiment)
    write(args.out, [build(given) for build in BUILDERS], given.parents)


if __name__ == "__main__":
    main()
