"""Small Markdown builders shared by every report page."""
from __future__ import annotations

import pandas as pd

from cg.report.runs import METRICS


def fmt(value: float | None) -> str:
    return "-" if value is None or pd.isna(value) else f"{value:.3f}"


def delta(ours: float | None, paper: float | None) -> str:
    return "-" if ours is None or paper is None or pd.isna(ours) else f"{ours - paper:+.3f}"


def comparison_row(label: str, run: pd.Series | None, paper: dict | None, metrics=("mAP", "hit1", "hit3", "hit5")) -> dict:
    """One table row: for each metric, ours, the paper's, and the difference."""
    row = {"": label}
    for m in metrics:
        ours = None if run is None else run.get(f"metrics.test_{m}")
        published = None if paper is None else paper.get(m)
        row[f"{m}"] = fmt(ours)
        row[f"{m} (paper)"] = fmt(published)
        row[f"{m} Δ"] = delta(ours, published)
    return row


def metric_row(label: str, run: pd.Series | None, metrics=METRICS) -> dict:
    return {"": label, **{m: fmt(None if run is None else run.get(f"metrics.test_{m}")) for m in metrics}}


def table(rows: list[dict]) -> str:
    return pd.DataFrame(rows).to_markdown(index=False, disable_numparse=True) + "\n"


def provenance(runs: pd.DataFrame) -> str:
    """Which runs a page was built from: commands, commits and run dates (never the generation time)."""
    if runs.empty:
        return "_No runs found._\n"
    dates = pd.to_datetime(runs["start_time"], utc=True)
    lines = [
        f"Built by `python -m cg.report` from {len(runs)} MLflow runs, started "
        f"{dates.min():%Y-%m-%d %H:%M} to {dates.max():%Y-%m-%d %H:%M} UTC, at commit(s) "
        + ", ".join(f"`{c[:12]}`" for c in sorted(runs["tags.cg.commit"].dropna().unique())) + ".",
        "",
        "Commands:",
        "",
        *[f"- `{c}`" for c in sorted(runs["tags.cg.command"].dropna().unique())],
    ]
    return "\n".join(lines) + "\n"


def fmt_mean_std(stats: tuple[float, float, int] | None) -> str:
    """``0.456 ± 0.012 (n=5)``; ``-`` when there is nothing to show."""
    if stats is None:
        return "-"
    mean, std, n = stats
    return f"{mean:.3f} ± {std:.3f} (n={n})"
