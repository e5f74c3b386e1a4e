"""reports/images.md: Tables II-IV (image features, seen categories), next to the paper's numbers."""
from __future__ import annotations

import pandas as pd

from cg.report.markdown import comparison_row, provenance, table
from cg.report.runs import latest, select

ARCHS = [("ConvNeXt", "convnext"), ("ViT", "vit"), ("RN50", "rn50")]
TABLES = [  # (paper table, title, method, inference)
    ("table2", "Table II: untuned CLIP (image embeddings vs room text embeddings)", "zero_shot", "nodes"),
    ("table3", "Table III: CLIPGraphs, GCN on image nodes", "clipgraphs", "nodes"),
    ("table4", "Table IV: CLIPGraphs trained on images, queried with object text embeddings", "clipgraphs", "text"),
]
NOT_RUN = "not run: needs image features, see README"


def image_runs(runs: pd.DataFrame, method: str, inference: str, arch: str) -> pd.DataFrame:
    chosen = select(runs, method=method, features="images", protocol="seen", inference=inference, arch=arch)
    if method == "clipgraphs":
        chosen = select(chosen, model="gcn", loss="clipgraphs", edges="paper", sampling="room_anchor")
    return chosen


def label(name: str, run: pd.Series | None) -> str:
    if run is None:
        return name
    synthetic = run.get("tags.cg.features.random_init") == "true"
    return f"{name} (synthetic: random-init encoder)" if synthetic else name


def build(runs: pd.DataFrame, paper: dict) -> str:
    parts = ["# Image features: Tables II-IV (seen categories, 15:5:10 images per object)\n"]
    used = []
    for key, title, method, inference in TABLES:
        rows = []
        for name, arch in ARCHS:
            run = latest(image_runs(runs, method, inference, arch))
            if run is not None:
                used.append(run)
            row = comparison_row(label(name, run), run, paper[key].get(arch))
            rows.append({**row, "note": NOT_RUN if run is None else ""})
        parts += [f"## {title}\n", table(rows)]
    parts.insert(1, provenance(pd.DataFrame(used)))
    parts.append("Rows marked synthetic come from generated images encoded by a randomly initialised "
                 "open_clip model: they test the pipeline and say nothing about CLIPGraphs.\n")
    return "\n".join(parts) + "\n"
