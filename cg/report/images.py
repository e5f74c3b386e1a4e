"""reports/images.md: Tables II-IV (image features, seen categories), next to the paper's numbers."""
from __future__ import annotations

import pandas as pd

from cg.report.defaults import NUMBERS
from cg.report.markdown import comparison_row, table
from cg.report.page import Inputs, Page, used_runs
from cg.report.recipes import Recipe, other_configurations, recipe, split
from cg.report.runs import per_seed, select

ARCHS = [("ConvNeXt", "convnext"), ("ViT", "vit"), ("RN50", "rn50")]
TABLES = [  # (paper table, title, method, inference)
    ("table2", "Table II: untuned CLIP (image embeddings vs room text embeddings)", "zero_shot", "nodes"),
    ("table3", "Table III: CLIPGraphs, GCN on image nodes", "clipgraphs", "nodes"),
    ("table4", "Table IV: CLIPGraphs trained on images, queried with object text embeddings", "clipgraphs", "text"),
]
NOT_RUN = "not run: needs image features, see README"
COMMANDS = {  # the README's commands that fill each table
    "zero_shot": "python -m cg.run -m method=zero_shot protocol=seen features=images arch={arch} images=DIR",
    "clipgraphs": "python -m cg.run -m protocol=seen features=images inference={inference} arch={arch} images=DIR",
}


def image_split(runs: pd.DataFrame, defaults: dict, method: str, inference: str,
                arch: str) -> tuple[pd.DataFrame, pd.DataFrame, Recipe]:
    """(the runs of one cell's README command, those with its choices that changed something else, the
    command); CLIPGraphs cells keep the paper's choice in every other group.

    T and K are not held: no ablation varies them on images, and small image sets need a smaller K.
    """
    setting = {"method": method, "features": "images", "protocol": "seen", "inference": inference, "arch": arch}
    if method == "clipgraphs":
        setting = {**{k: v for k, v in defaults.items() if k not in NUMBERS}, **setting}
    cell = recipe(tuple(f"{k}={v}" for k, v in setting.items()))
    return (*split(select(runs, **setting), cell, free=NUMBERS), cell)


def image_runs(runs: pd.DataFrame, defaults: dict, method: str, inference: str, arch: str) -> pd.DataFrame:
    """The newest run of each seed for one cell, among the runs of its command."""
    return per_seed(image_split(runs, defaults, method, inference, arch)[0])


def synthetic(runs: pd.DataFrame) -> bool:
    """Whether any of ``runs`` encoded generated images with a randomly initialised encoder (a pipeline test)."""
    column = "tags.cg.features.random_init"
    return not runs.empty and column in runs and runs[column].eq("true").any()


def label(name: str, runs: pd.DataFrame) -> str:
    return f"{name} (synthetic: random-init encoder)" if synthetic(runs) else name


def build(inputs: Inputs) -> Page:
    sections, used, missing, others = [], [], [], []
    for key, title, method, inference in TABLES:
        rows = []
        for name, arch in ARCHS:
            kept, left, cell = image_split(inputs.runs, inputs.defaults, method, inference, arch)
            runs = per_seed(kept)
            used.append(runs)
            said = other_configurations(left, cell, NUMBERS, "this cell's choices")
            others += [f"- {title.split(':')[0]}, {name}: {said}"] if said else []
            row = comparison_row(label(name, runs), runs, inputs.paper[key].get(arch))
            rows.append({**row, "note": NOT_RUN if runs.empty else ""})
            if runs.empty:
                command = COMMANDS[method].format(arch=arch, inference=inference)
                missing.append(f"{title.split(':')[0]}, {name}: no image-feature runs; `{command}`.")
        sections += [f"## {title}\n", table(rows)]
    sections.append("Rows marked synthetic come from generated images encoded by a randomly initialised "
                    "open_clip model: they test the pipeline and say nothing about CLIPGraphs. Several seeds "
                    "show mean ± std (n=seeds); Δ is the mean minus the paper's value.\n")
    if others:
        sections += ["## Other configurations\n", "Runs with a cell's choices whose config departs elsewhere from "
                     "the cell's command: in no table above.\n", *others, ""]
    return Page("images.md", "Image features: Tables II-IV (seen categories, 15:5:10 images per object)",
                "Tables II-IV (image features, seen categories)", used_runs(used), sections, missing)
