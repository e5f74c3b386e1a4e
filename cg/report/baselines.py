"""reports/baselines.md: Table I, the GPT-3 row of Table V and Housekeep's score matrices."""
from __future__ import annotations

import mlflow
import pandas as pd
from mlflow.exceptions import MlflowException

from cg.evaluate.metrics import TIE_POLICIES
from cg.report.markdown import comparison_row, fmt, metric_row, table
from cg.report.page import Inputs, Page, used_runs
from cg.report.recipes import Recipe, other_configurations, recipe, split
from cg.report.runs import latest, mean_std, per_seed, select

TABLE1 = [("ConvNeXt", "convnext"), ("ViT", "vit"), ("RN50", "rn50"), ("RoBERTa", "roberta"), ("GloVe", "glove")]
CLIP_TEXT = ("convnext", "vit", "rn50")
HOUSEKEEP = [("GloVe-CM", "housekeep_glove_cm"), ("RoBERTa-CM", "housekeep_roberta_cm"), ("ZS-MLM", "housekeep_zs_mlm")]
LABELS = dict((enc, label) for label, enc in TABLE1 + HOUSEKEEP + [("GPT-3", "gpt3")])
TABLE1_COMMAND = "python -m cg.run -m method=baseline encoder=vit,rn50,convnext,roberta,glove"


def encoder_split(runs: pd.DataFrame, encoder: str) -> tuple[pd.DataFrame, pd.DataFrame, Recipe]:
    """(the baseline runs of ``encoder`` that ran its command, those that changed something else, the command)."""
    cell = recipe(("method=baseline", f"encoder={encoder}"))
    return (*split(select(runs, method="baseline", encoder=encoder), cell), cell)


def encoder_runs(runs: pd.DataFrame, encoder: str) -> pd.DataFrame:
    """The newest baseline run of each seed for one encoder (baselines are deterministic: usually one)."""
    return per_seed(encoder_split(runs, encoder)[0])


def left_out(runs: pd.DataFrame) -> list[str]:
    """A line per encoder whose baseline runs include other configurations (kept out of every table here)."""
    lines = []
    for enc, label in LABELS.items():
        _, left, cell = encoder_split(runs, enc)
        said = other_configurations(left, cell, who=f"`encoder={enc}`")
        lines += [f"- {label}: {said}"] if said else []
    return ["\n## Other configurations\n", "Baseline runs whose config departs from `python -m cg.run method=baseline "
            "encoder=E` (another tie policy, say): in no table above.\n", *lines, ""] if lines else []


def best_encoder(runs: pd.DataFrame, encoders=tuple(enc for _, enc in TABLE1)) -> str | None:
    """The encoder among ``encoders`` with the best mean test mAP (ties: the first listed), or None."""
    scored = [(mean_std(encoder_runs(runs, enc), "test_mAP"), enc) for enc in encoders]
    scored = [(stats[0], -i, enc) for i, (stats, enc) in enumerate(scored) if stats is not None]
    return max(scored)[2] if scored else None


def notes_of(run: pd.Series | None) -> list[str]:
    """The notes a run logged (repairs, dropped rooms, ties), if any."""
    if run is None:
        return []
    try:
        return mlflow.artifacts.load_text(f"runs:/{run.run_id}/test_notes.txt").splitlines()
    except (MlflowException, OSError):  # a run without notes has no such artifact
        return []


def tie_table(run: pd.Series | None) -> str:
    rows = [{"tie policy": p, **{f"Top-{k}": fmt(None if run is None else run.get(f"metrics.test_hit{k}_{p}")) for k in (1, 3, 5)}}
            for p in TIE_POLICIES]
    return table(rows)


def missing_of(cells: dict[str, pd.DataFrame]) -> list[str]:
    lines = []
    for enc, runs in cells.items():
        if runs.empty:
            lines.append(f"{LABELS[enc]} (`encoder={enc}`): no finished baseline run; "
                         f"`python -m cg.run method=baseline encoder={enc}`.")
    return lines


def build(inputs: Inputs) -> Page:
    cells = {enc: encoder_runs(inputs.runs, enc) for enc in LABELS}
    paper = inputs.paper
    gpt, glove = latest(cells["gpt3"]), latest(cells["glove"])
    sections = [
        "## Table I: language embeddings (cosine similarity of object and room names)\n",
        table([comparison_row(label, cells[enc], paper["table1"].get(enc)) for label, enc in TABLE1]),
        *([f"Missing cells (`-`) are runs not made yet: `{TABLE1_COMMAND}`.\n"]
          if any(cells[enc].empty for _, enc in TABLE1) else []),
        "### GloVe ties\n",
        "mAP follows scikit-learn (tied scores share one threshold). Hit@k depends on how ties are broken; "
        "our headline uses the expected value over random tie orders. All four policies:\n",
        tie_table(glove),
        *[f"- {n}" for n in notes_of(glove)],
        "\n## Table V, GPT-3 row\n",
        table([comparison_row("GPT-3", cells["gpt3"], paper["table5"]["gpt3"])]),
        gpt3_note(gpt, paper["table5"]["gpt3"]),
        "\n## Housekeep's object-room score matrices (not in the paper)\n",
        table([metric_row(label, latest(cells[enc])) for label, enc in HOUSEKEEP]),
        *[f"- {label}: {n}" for label, enc in HOUSEKEEP for n in notes_of(latest(cells[enc]))],
        "",
        *left_out(inputs.runs),
    ]
    return Page("baselines.md", "Baselines: Table I, GPT-3 (Table V) and Housekeep",
                "Table I (language embeddings), Table V's GPT-3 row, Housekeep's score matrices",
                used_runs(list(cells.values())), sections, missing_of(cells))


def gpt3_note(run: pd.Series | None, paper: dict) -> str:
    if run is None:
        return ""
    notes = notes_of(run)
    ours, n = run.get("metrics.test_mAP"), run.get("metrics.test_n_objects")
    covered = "the objects they cover" if n is None or pd.isna(n) else f"the {int(n)} objects they cover"
    why = (
        f"Our GPT-3 mAP is {fmt(ours)} against the paper's {paper['mAP']:.2f}. We evaluate the released "
        f"rankings on {covered}, against the released ground truth; the paper does not say which objects "
        "or ground truth its number used, and the file needed the repairs below (a repeated room keeps its "
        "best position; missing rooms rank last)."
    )
    return "\n".join([why, "", *[f"- {n}" for n in notes]]) + "\n"
