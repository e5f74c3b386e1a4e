"""What every page builder receives (``Inputs``) and returns (``Page``), and how a page becomes Markdown."""
from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd

from cg.report.markdown import missing_section, provenance
from cg.report.runs import ParentRun


@dataclass(frozen=True)
class Inputs:
    """Everything a page is built from: runs read back from MLflow and the config's paper setting."""

    runs: pd.DataFrame  # finished job runs outside any sweep study, oldest first
    trials: pd.DataFrame  # finished sweep-trial runs (param ``sweep.study``)
    parents: dict[str, ParentRun]  # parent run id -> its command (a multirun's full ``-m`` line) and times
    paper: dict  # paper.yaml
    defaults: dict[str, object]  # the paper setting: group choices, loss.temperature, sampling.k
    unfinished: dict[str, int] = field(default_factory=dict)  # runs left out, by why (cg.report.runs.unfinished)


@dataclass(frozen=True)
class Page:
    """One report page: its sections, the runs behind them, what is missing, and figures to write beside it."""

    name: str  # file name under the output folder
    title: str
    summary: str  # one line for reports/README.md
    used: pd.DataFrame
    sections: list[str]
    missing: list[str] = field(default_factory=list)
    figures: dict[str, bytes] = field(default_factory=dict)  # file name -> PNG bytes


def used_runs(frames: list[pd.DataFrame | pd.Series | None]) -> pd.DataFrame:
    """The distinct runs among ``frames`` (frames of runs, single runs or None), oldest first."""
    parts = [f.to_frame().T if isinstance(f, pd.Series) else f for f in frames if f is not None and len(f)]
    if not parts:
        return pd.DataFrame()
    runs = pd.concat(parts).drop_duplicates("run_id")
    return runs.sort_values(["start_time", "run_id"]).reset_index(drop=True)


def render(page: Page, parents: dict[str, ParentRun], unfinished: dict[str, int] | None = None) -> str:
    """The page's Markdown: title, provenance of its runs (and the unfinished ones left out), its sections,
    the missing cells."""
    parts = [f"# {page.title}\n", provenance(page.used, parents), skipped_line(unfinished or {}),
             *page.sections, missing_section(page.missing)]
    return "\n".join(part for part in parts if part)


def skipped_line(unfinished: dict[str, int]) -> str:
    """``Left out: 3 runs that did not finish (2 process died, 1 failed).`` or nothing."""
    if not unfinished:
        return ""
    reasons = ", ".join(f"{n} {why}" for why, n in unfinished.items())
    return f"Left out: {sum(unfinished.values())} runs of the store that did not finish ({reasons}).\n"
