"""``python -m cg.report [--out DIR]``: rebuild the Markdown reports (and sweep figures) from MLflow alone."""
from __future__ import annotations

import os
from pathlib import Path

from cg.errors import CommandLine, reported
from cg.outputs import OUTPUT_ENV, output_root


def main(argv: list[str] | None = None) -> None:
    parser = CommandLine(prog="python -m cg.report", description=__doc__)
    parser.add_argument("--out", type=Path, default=output_root() / "reports",
                        help=f"folder to write (default: ${OUTPUT_ENV} or outputs, then /reports)")
    parser.add_argument("--tracking-uri", default=os.environ.get("MLFLOW_TRACKING_URI", "sqlite:///mlflow.db"))
    parser.add_argument("--experiment", default="clipgraphs")
    args = parser.parse_args(argv)
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")  # one bar per artifact read drowns the output
    # imported after the arguments: reading the store loads MLflow and pandas (~3 s), which --help and a bad
    # argument do not need
    from cg.report.reports import build_reports

    with reported():
        build_reports(args.tracking_uri, args.experiment, args.out)


if __name__ == "__main__":
    main()
