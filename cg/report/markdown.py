"""Small Markdown builders shared by every report page."""
from __future__ import annotations

from collections import Counter

import pandas as pd

from cg.report.runs import METRICS, ParentRun, mean_std

PAPER_METRICS = (("mAP", "mAP"), ("hit1", "Top-1"), ("hit3", "Top-3"), ("hit5", "Top-5"))  # (metric, the paper's column)


def fmt(value: float | None) -> str:
    return "-" if value is None or pd.isna(value) else f"{value:.3f}"


def signed(value: float) -> str:
    """``+0.012``; a difference that rounds to zero reads ``+0.000`` whatever its sign."""
    text = f"{value:+.3f}"
    return "+0.000" if text == "-0.000" else text


def delta(ours: float | None, paper: float | None) -> str:
    return "-" if ours is None or paper is None or pd.isna(ours) else signed(ours - paper)


def fmt_mean_std(stats: tuple[float, float, int] | None) -> str:
    """``0.456 ± 0.012 (n=5)``; ``-`` when there is nothing to show."""
    if stats is None:
        return "-"
    mean, std, n = stats
    return f"{mean:.3f} ± {std:.3f} (n={n})"


def fmt_seeds(stats: tuple[float, float, int] | None) -> str:
    """The single value of one seed, mean ± std over several."""
    if stats is not None and stats[2] == 1:
        return fmt(stats[0])
    return fmt_mean_std(stats)


def comparison_row(label: str, runs: pd.DataFrame | None, paper: dict | None, metrics=PAPER_METRICS) -> dict:
    """One row in the paper's layout: for each metric ours (one per seed in ``runs``), the paper's, the difference."""
    row = {"": label}
    for metric, column in metrics:
        stats = None if runs is None else mean_std(runs, f"test_{metric}")
        published = None if paper is None else paper.get(metric)
        row[column] = fmt_seeds(stats)
        row[f"{column} (paper)"] = fmt(published)
        row[f"{column} Δ"] = delta(None if stats is None else stats[0], published)
    return row


def metric_row(label: str, run: pd.Series | None, metrics=METRICS) -> dict:
    return {"": label, **{m: fmt(None if run is None else run.get(f"metrics.test_{m}")) for m in metrics}}


def table(rows: list[dict]) -> str:
    return pd.DataFrame(rows).to_markdown(index=False, disable_numparse=True) + "\n"


def commands(runs: pd.DataFrame, parents: dict[str, ParentRun]) -> list[str]:
    """One line per command that made ``runs``; jobs of a multirun or a sweep study show their parent's command."""
    parent = runs["tags.mlflow.parentRunId"] if "tags.mlflow.parentRunId" in runs else pd.Series(None, index=runs.index)
    own = runs["tags.cg.command"] if "tags.cg.command" in runs else pd.Series(None, index=runs.index)
    counts: Counter = Counter()
    for parent_id, own_command in zip(parent, own):
        if isinstance(parent_id, str) and parent_id in parents:
            counts[(parents[parent_id].command, "parent")] += 1
        elif isinstance(own_command, str):
            counts[(own_command, "run")] += 1
    return [f"- `{command}`: parent run, {n} of its runs used here" if kind == "parent"
            else f"- `{command}`: {n} run{'s' if n > 1 else ''}" for (command, kind), n in sorted(counts.items())]


def short_commit(commit: str) -> str:
    """The first 12 characters of a ``cg.commit`` tag, keeping its ``-dirty`` mark (a run whose tracked
    files differed from that commit, e.g. after a sweep rewrote its best-config file)."""
    return commit[:12] + ("-dirty" if commit.endswith("-dirty") else "")


def provenance(runs: pd.DataFrame, parents: dict[str, ParentRun]) -> str:
    """Which runs a page was built from: commands, commits and run dates (never the generation time)."""
    if runs.empty:
        return "_No runs found._\n"
    dates = pd.to_datetime(runs["start_time"], utc=True)
    commits = sorted({short_commit(c) for c in runs["tags.cg.commit"].dropna()}) if "tags.cg.commit" in runs else []
    lines = [
        f"Built by `python -m cg.report` from {len(runs)} MLflow runs, started "
        f"{dates.min():%Y-%m-%d %H:%M} to {dates.max():%Y-%m-%d %H:%M} UTC, at commit(s) "
        + (", ".join(f"`{c}`" for c in commits) or "unknown") + ".",
        "",
        *machines(runs),
        "Commands:",
        "",
        *commands(runs, parents),
    ]
    return "\n".join(lines) + "\n"


def machines(runs: pd.DataFrame) -> list[str]:
    """The machines and thread counts the runs ran with (tags ``cg.machine``, ``cg.threads``), and a warning
    when there is more than one machine: their numbers may differ in the last digits."""
    column, threads = "tags.cg.machine", "tags.cg.threads"
    if column not in runs or runs[column].dropna().empty:
        return ["Machine: not recorded (runs older than the machine tags).", ""]
    found = runs.groupby([runs[column].fillna("not recorded"),
                          runs[threads].fillna("?") if threads in runs else "?"]).size()
    lines = [f"- {machine}, {n_threads} thread(s): {n} runs" for (machine, n_threads), n in sorted(found.items())]
    names = runs[column].dropna().unique()
    head = (f"Machines: {len(names)} (their float rounding can differ, so numbers may move in the last digits "
            "between them; `python -m cg.rerun` checks a store):" if len(names) > 1 else "Machine:")
    return [head, "", *lines, ""]


def missing_section(missing: list[str]) -> str:
    """The page's closing list of cells without runs, each saying why and what fills it."""
    if not missing:
        return "## Missing cells\n\nNone: every cell on this page has runs.\n"
    return "## Missing cells\n\n" + "\n".join(f"- {m}" for m in missing) + "\n"
