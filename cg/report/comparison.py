"""reports/comparison.md: Table V, CLIPGraphs against GPT-3 and the best language encoder of Table I."""
from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from cg.report import images, unseen
from cg.report.baselines import LABELS, TABLE1, TABLE1_COMMAND, best_encoder, encoder_runs
from cg.report.markdown import PAPER_METRICS, comparison_row, table
from cg.report.page import Inputs, Page, used_runs
from cg.report.runs import mean_std

OURS = "Our [GCN-CLIP] (Table III, ViT)"


@dataclass(frozen=True)
class Ours:
    """The runs standing for CLIPGraphs in Table V and in the H3 tests."""

    label: str
    runs: pd.DataFrame
    comparable: bool  # image features on seen categories, as the paper's row; else text features, unseen


def best_text_clipgraphs(inputs: Inputs) -> tuple[str, pd.DataFrame] | None:
    """The published recipe on text features, unseen categories: the backbone with the best mean val mAP.

    Chosen on validation so that the test numbers shown stay unbiased by the choice.
    """
    scored = []
    for i, (name, arch) in enumerate(unseen.ARCHS):
        runs = unseen.cell_runs(inputs.runs, inputs.defaults, arch, "clipgraphs", "gcn")
        stats = mean_std(runs, "best_val_mAP")
        if stats is not None:
            scored.append((stats[0], -i, name, runs))
    if not scored:
        return None
    _, _, name, runs = max(scored, key=lambda s: s[:2])
    return name, runs


def ours(inputs: Inputs) -> Ours | None:
    """Table III's ViT runs when there are any, else the best text-feature CLIPGraphs runs (not comparable)."""
    image = images.image_runs(inputs.runs, inputs.defaults, "clipgraphs", "nodes", "vit")
    if not image.empty:
        return Ours(images.label(OURS, image), image, True)
    text = best_text_clipgraphs(inputs)
    if text is None:
        return None
    name, runs = text
    return Ours(f"CLIPGraphs on text features, unseen categories, {name} (NOT comparable)", runs, False)


def objects(runs: pd.DataFrame | None) -> str:
    stats = None if runs is None else mean_std(runs, "test_n_objects")
    return "-" if stats is None else f"{stats[0]:.0f}"


def paper_best_sources(paper: dict) -> str:
    """Which Table I rows the paper's best-language-encoder values come from, metric by metric."""
    names = dict((enc, label) for label, enc in TABLE1)
    best = paper["table5"]["best_language_encoder"]
    said = []
    for metric, column in PAPER_METRICS:
        sources = [names[enc] for enc, row in paper["table1"].items() if row.get(metric) == best.get(metric)]
        said.append(f"{column} from {' / '.join(sources) or 'no Table I row'}")
    return ("The paper's best-language-encoder row takes each column from Table I separately (" + ", ".join(said)
            + "); ours is one encoder, the one with the best test mAP in our Table I, chosen by the report.\n")


def build(inputs: Inputs) -> Page:
    paper, runs = inputs.paper["table5"], inputs.runs
    chosen, best = ours(inputs), best_encoder(runs)
    gpt = encoder_runs(runs, "gpt3")
    language = None if best is None else encoder_runs(runs, best)
    rows, missing = [], []
    if chosen is None or not chosen.comparable:
        rows.append({**comparison_row(OURS, None, paper["clipgraphs"]), "objects": "-", "note": images.NOT_RUN})
        missing.append(f"{OURS}: no image-feature CLIPGraphs run; `{images.COMMANDS['clipgraphs'].format(arch='vit', inference='nodes')}`.")
    if chosen is None:
        missing.append("No CLIPGraphs run on text features either (the paper setting, with a val mAP to pick the "
                       "backbone by); `python -m cg.run arch=vit`.")
    else:
        note = "" if chosen.comparable else "text features, unseen objects; the paper's row is images, seen objects"
        rows.append({**comparison_row(chosen.label, chosen.runs, paper["clipgraphs"] if chosen.comparable else None),
                     "objects": objects(chosen.runs), "note": note})
    rows.append({**comparison_row("GPT-3", gpt, paper["gpt3"]), "objects": objects(gpt), "note": ""})
    label = "Best language encoder [Table I]" + ("" if best is None else f": {LABELS[best]}")
    rows.append({**comparison_row(label, language, paper["best_language_encoder"]), "objects": objects(language), "note": ""})
    if gpt.empty:
        missing.append("GPT-3: no finished run; `python -m cg.run method=baseline encoder=gpt3`.")
    if best is None:
        missing.append(f"Best language encoder: no Table I runs; `{TABLE1_COMMAND}`.")
    sections = [
        "## Table V: final comparison\n",
        table(rows),
        "`objects` is the number of test objects each row is scored on. Several seeds show mean ± std (n=seeds); "
        "Δ is the mean minus the paper's value. A row marked NOT comparable has no paper value to compare with.\n",
        paper_best_sources(inputs.paper),
    ]
    used = used_runs([None if chosen is None else chosen.runs, gpt, language])
    return Page("comparison.md", "Final comparison: Table V", "Table V: CLIPGraphs vs GPT-3 vs the best language encoder",
                used, sections, missing)
