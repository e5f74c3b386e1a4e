"""reports/baselines.md: Table I, the GPT-3 row of Table V and Housekeep's score matrices."""
from __future__ import annotations

import mlflow
import pandas as pd

from cg.evaluate.metrics import TIE_POLICIES
from cg.report.markdown import comparison_row, fmt, metric_row, provenance, table
from cg.report.runs import latest, select

TABLE1 = [("ConvNeXt", "convnext"), ("ViT", "vit"), ("RN50", "rn50"), ("RoBERTa", "roberta"), ("GloVe", "glove")]
HOUSEKEEP = [("GloVe-CM", "housekeep_glove_cm"), ("RoBERTa-CM", "housekeep_roberta_cm"), ("ZS-MLM", "housekeep_zs_mlm")]


def notes_of(run: pd.Series | None) -> list[str]:
    """The notes a run logged (repairs, dropped rooms, ties), if any."""
    if run is None:
        return []
    try:
        return mlflow.artifacts.load_text(f"runs:/{run.run_id}/test_notes.txt").splitlines()
    except Exception:  # a run without notes has no such artifact
        return []


def tie_table(run: pd.Series | None) -> str:
    rows = [{"tie policy": p, **{f"Top-{k}": fmt(None if run is None else run.get(f"metrics.test_hit{k}_{p}")) for k in (1, 3, 5)}}
            for p in TIE_POLICIES]
    return table(rows)


def build(runs: pd.DataFrame, paper: dict) -> str:
    base = select(runs, method="baseline")
    pick = {enc: latest(select(base, encoder=enc)) for _, enc in TABLE1 + HOUSEKEEP + [("GPT-3", "gpt3")]}
    used = pd.DataFrame([r for r in pick.values() if r is not None])
    gpt, glove = pick["gpt3"], pick["glove"]
    parts = [
        "# Baselines: Table I, GPT-3 (Table V) and Housekeep\n",
        provenance(used),
        "## Table I: language embeddings (cosine similarity of object and room names)\n",
        table([comparison_row(label, pick[enc], paper["table1"].get(enc)) for label, enc in TABLE1]),
        "Missing cells (`-`) are runs not made yet: `python -m cg.run -m method=baseline encoder=vit,rn50,convnext,roberta,glove`.\n",
        "### GloVe ties\n",
        "mAP follows scikit-learn (tied scores share one threshold). Hit@k depends on how ties are broken; "
        "our headline uses the expected value over random tie orders. All four policies:\n",
        tie_table(glove),
        *[f"- {n}" for n in notes_of(glove)],
        "\n## Table V, GPT-3 row\n",
        table([comparison_row("GPT-3", gpt, paper["table5"]["gpt3"])]),
        gpt3_note(gpt, paper["table5"]["gpt3"]),
        "\n## Housekeep's object-room score matrices (not in the paper)\n",
        table([metric_row(label, pick[enc]) for label, enc in HOUSEKEEP]),
        *[f"- {label}: {n}" for label, enc in HOUSEKEEP for n in notes_of(pick[enc])],
    ]
    return "\n".join(parts) + "\n"


def gpt3_note(run: pd.Series | None, paper: dict) -> str:
    if run is None:
        return ""
    notes = notes_of(run)
    ours = run.get("metrics.test_mAP")
    why = (
        f"Our GPT-3 mAP is {ours:.3f} against the paper's {paper['mAP']:.2f}. We evaluate the released "
        f"rankings on the {int(run.get('metrics.test_n_objects'))} objects they cover, against the released "
        "ground truth; the paper does not say which objects or ground truth its 0.66 used, and the file "
        "needed the repairs below (a repeated room keeps its best position; missing rooms rank last)."
    )
    return "\n".join([why, "", *[f"- {n}" for n in notes]]) + "\n"
