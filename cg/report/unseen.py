"""reports/unseen.md: unseen categories (Housekeep's object split), text features, per backbone."""
from __future__ import annotations

import pandas as pd

from cg.report.markdown import fmt_mean_std, table
from cg.report.page import Inputs, Page, used_runs
from cg.report.runs import mean_std, per_seed, select

ARCHS = [("ViT-H/14", "vit"), ("RN50", "rn50"), ("ConvNeXt-B", "convnext")]
COLUMNS = [  # (label, method, model, experiment file): what each column holds
    ("zero-shot CLIP", "zero_shot", None, None),
    ("CLIPGraphs as published (gcn)", "clipgraphs", "gcn", None),
    ("no graph (mlp)", "clipgraphs", "mlp", None),
    ("ours: residual GCN", "clipgraphs", "gcn_residual", None),
    ("ours: propagation", "clipgraphs", "propagation", "ours_propagation"),
]
TEXT = {"protocol": "unseen", "features": "released_text"}


def cell_runs(runs: pd.DataFrame, defaults: dict, arch: str, method: str, model: str | None,
              experiment: str | None = None) -> pd.DataFrame:
    """The newest run of each seed for one cell; trained cells keep the paper setting in every other axis
    (an experiment file's cell: its runs, which may change that setting, e.g. the learning rate)."""
    if method != "clipgraphs":
        return per_seed(select(runs, method=method, arch=arch, **TEXT))
    if experiment is not None:
        return per_seed(select(runs, method=method, arch=arch, model=model, experiment=experiment, **TEXT))
    return per_seed(select(runs, **{**defaults, **TEXT, "arch": arch, "model": model}))


def command(arch: str, method: str, model: str | None, experiment: str | None = None) -> str:
    if experiment is not None:
        return f"python -m cg.run +experiment={experiment} arch={arch}"
    if method == "clipgraphs":
        return f"python -m cg.run arch={arch} model={model}"
    return f"python -m cg.run method={method} arch={arch}"


def missing_of(cells: dict) -> list[str]:
    return [f"{name} / {label}: no finished run in the paper setting; `{command(arch, method, model, experiment)}` "
            "(add `seed=` values for more seeds)."
            for name, arch in ARCHS for label, method, model, experiment in COLUMNS if cells[(arch, label)].empty]


def build(inputs: Inputs) -> Page:
    cells = {(arch, label): cell_runs(inputs.runs, inputs.defaults, arch, method, model, experiment)
             for _, arch in ARCHS for label, method, model, experiment in COLUMNS}
    used = used_runs(list(cells.values()))
    parts = ["Housekeep's object split (110 train / 27 val / 132 test objects), one node per object from the "
             "released CLIP text embeddings, rooms from room-name embeddings. Mean ± std over seeds of the "
             "test metric; model selection (early stopping) uses val mAP only.\n"]
    for metric, title in (("test_mAP", "Test mAP"), ("test_hit1", "Test Hit@1"), ("best_val_mAP", "Val mAP (selection)")):
        rows = [{"backbone": label, **{col: fmt_mean_std(mean_std(cells[(arch, col)], metric)) for col, *_ in COLUMNS}}
                for label, arch in ARCHS]
        parts += [f"## {title}\n", table(rows)]
    parts.append(verdict(cells))
    parts.append(annotation_agreement(used))
    return Page("unseen.md", "Unseen categories: test objects never seen in training",
                "unseen categories: zero-shot vs CLIPGraphs vs the no-graph ablation vs our variants",
                used, [p for p in parts if p], missing_of(cells))


def annotation_agreement(runs: pd.DataFrame) -> str:
    """How the room with the best-scored receptacle in Housekeep's annotations agrees with the released truth."""
    column = "tags.cg.annotation_gt.agree"
    if runs.empty or column not in runs or runs[column].dropna().empty:
        return ""
    run = runs.dropna(subset=[column]).iloc[-1]
    agree, n = int(float(run[column])), int(float(run["tags.cg.annotation_gt.n"]))
    return ("## Annotations vs the released ground truth\n\n"
            f"The paper derives each object's room from Housekeep's annotations (the room holding the "
            f"highest positive-scored receptacle). That room equals the released ground truth "
            f"(`all_obj_rel.npy`, which every metric here uses) for {agree} of {n} objects ({agree / n:.1%}). "
            "The graph's type-4 edges follow the released truth; their weights are the annotation soft scores.\n")


def verdict(cells: dict) -> str:
    """One sentence per backbone: does the published recipe / our variant beat zero-shot on test mAP?"""
    lines = ["## Reading\n"]
    for label, arch in ARCHS:
        zero = mean_std(cells[(arch, "zero-shot CLIP")], "test_mAP")
        if zero is None:
            lines.append(f"- {label}: not run yet.")
            continue
        said = []
        for column, *_ in COLUMNS[1:]:
            stats = mean_std(cells[(arch, column)], "test_mAP")
            if stats is not None:
                word = "beats" if stats[0] > zero[0] else "does not beat"
                said.append(f"{column} {word} zero-shot ({stats[0]:.3f} vs {zero[0]:.3f})")
        lines.append(f"- {label}: " + ("; ".join(said) if said else "no trained runs yet") + ".")
    return "\n".join(lines) + "\n"
