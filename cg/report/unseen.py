"""reports/unseen.md: unseen categories, text features: every method, both selections, Housekeep's split and
the nested cross-validation, gains over zero-shot as paired tests, and the issue's goals."""
from __future__ import annotations

import pandas as pd

from cg.evaluate.figures import png
from cg.report.confusions import confusions_png
from cg.report.markdown import fmt_seeds, signed, table
from cg.report.page import Inputs, Page, used_runs
from cg.report.plots import bars_figure
from cg.report.recipes import other_configurations
from cg.report.runs import mean_std
from cg.report.split_rooms import section as split_rooms
from cg.report.stats import RESAMPLES, SEED
from cg.report.unseen_cells import (ARCHS, ENSEMBLES, FOLDS, FREE, HOUSEKEEP, RECOMMENDED, SYSTEMS, ZERO_SHOT, System,
                                    Versus, cell_recipe, housekeep_runs, interval, nested_runs, split_cell,
                                    versus)

COLUMNS = ARCHS + ENSEMBLES
GOALS = {"gain": 0.10, "vit": 0.58, "nested_gain": 0.08}  # the targets (test mAP)
FIGURE = "unseen_bars.png"
CONFUSION = "unseen_confusion_vit.png"


def cell_runs(runs: pd.DataFrame, defaults: dict, arch: str, method: str, model: str | None,
              experiment: str | None = None) -> pd.DataFrame:
    """Housekeep's split, one run per seed, of a method (a trained one at the paper setting, or its
    experiment file's): what the other pages compare against."""
    params = {"method": method, **({"model": model} if model else {}), **({"experiment": experiment} if experiment else {})}
    return housekeep_runs(runs, defaults, System("", params), arch)


def command(arch: str, method: str, model: str | None, experiment: str | None = None) -> str:
    params = {"method": method, **({"model": model} if model else {}), **({"experiment": experiment} if experiment else {})}
    return System("", params).command(arch)


def _row(system: System, values: dict[str, str]) -> dict[str, str]:
    return {"method": system.label, "selection": "-" if system is ZERO_SHOT else system.selection, **values}


def _gain(v: Versus | None) -> str:
    if v is None or v.test is None:
        return "-"
    p = "-" if pd.isna(v.test.p) else f"{v.test.p:.2g}"
    return f"{signed(v.test.mean_diff)} (p={p})"


def build(inputs: Inputs) -> Page:
    cache: dict = {}
    house = {(i, arch): housekeep_runs(inputs.runs, inputs.defaults, s, arch)
             for i, s in enumerate(SYSTEMS) for _, arch in COLUMNS if arch in s.archs}
    nested = {(i, arch): nested_runs(inputs.runs, inputs.defaults, s, arch)
              for i, s in enumerate(SYSTEMS) if s.nested for _, arch in COLUMNS if arch in s.archs}
    gains = {key: versus(runs, house[(0, key[1])], cache) for key, runs in house.items() if key[0] and not runs.empty}
    nested_gains = {key: versus(runs, nested[(0, key[1])], cache) for key, runs in nested.items()
                    if key[0] and not runs.empty}
    tables = [
        ("Housekeep's split: test mAP",
         "mean ± std over seeds (the seed moves the cv folds and any training; one seed: its value)",
         lambda i, a: fmt_seeds(mean_std(house[(i, a)], "test_mAP")), house),
        ("Housekeep's split: test mAP gain over zero-shot",
         "mean over the 132 test objects of the per-object AP difference (each side averaged over its seeds), "
         "Wilcoxon signed-rank p, two-sided", lambda i, a: _gain(gains.get((i, a))), house),
        ("Housekeep's split: selection score", "val mAP (val) or mean held-out fold mAP (cv) of the chosen "
         "setting, train and val objects only: what chose it, not a test number",
         lambda i, a: fmt_seeds(mean_std(house[(i, a)], "best_val_mAP")), house),
        (f"Nested cross-validation: test mAP over {FOLDS} outer folds",
         f"all 269 objects in {FOLDS} seeded folds, each fold the test objects once (val: the next fold); settings "
         "chosen inside by the method's own selection; mean ± std over (fold seed, fold) runs (one: its value)",
         lambda i, a: fmt_seeds(mean_std(nested[(i, a)], "test_mAP")), nested),
        ("Nested cross-validation: test mAP gain over zero-shot",
         "paired over every object tested (all 269 once a fold seed's five folds ran), Wilcoxon p",
         lambda i, a: _gain(nested_gains.get((i, a))), nested),
    ]
    parts = [intro()]
    for title, says, cell, frames in tables:
        rows = [_row(s, {label: cell(i, arch) if (i, arch) in frames else "·" for label, arch in COLUMNS})
                for i, s in enumerate(SYSTEMS) if any((i, arch) in frames for _, arch in COLUMNS)]
        parts += [f"## {title}\n\n{says}.\n", table(rows)]
    figures = figure_of(house, nested, cache)
    parts.append(figure_section() if figures else "")
    confusion, drawn = confusion_of(house)
    figures.update(confusion)
    parts.append(confusion_section(drawn) if drawn else "")
    parts.append(left_out(inputs, house, nested))
    house_runs = used_runs(list(house.values()))
    parts.append(split_rooms(house_runs, used_runs(list(nested.values()))))
    parts.append(verdict(gains, nested_gains))
    parts.append(goals(house, nested))
    parts.append(annotation_agreement(house_runs))
    missing = missing_cells(house, nested)
    return Page("unseen.md", "Unseen categories: test objects never seen in training or selection",
                "unseen categories: zero-shot vs CLIPGraphs vs adapters of CLIP, Housekeep's split and nested CV",
                used_runs([*house.values(), *nested.values()]), parts, missing, figures)


def intro() -> str:
    weight = float(cell_recipe(RECOMMENDED, "vit", HOUSEKEEP).params["labels.housekeep_weight"])
    return ("One node per object from the released CLIP text embeddings, rooms from room-name embeddings. Every "
            "method's settings are chosen without the test objects: `selection=val` on the split's val objects "
            "(early stopping for trained graphs), `selection=cv` by 5 seeded folds over the train and val objects, "
            "`selection=cv_category` by 5 folds that each hold out whole coarse categories (as Housekeep's split "
            "does: its train, val and test objects share no category), each then a refit on all of them. The labels "
            f"of the Housekeep-label rows (`mixed`: {1 - weight:g} the released room + {weight:g} the soft scores, "
            "the weight `labels.housekeep_weight` of the recommended recipe) come from the annotations of the train "
            "and val objects only; test objects are always scored on the released ground truth. The recommended "
            f"recipe (`{RECOMMENDED.command('vit')}`): of the label weights 0, 0.25 and 0.5, 0.25 had the best "
            "category-held-out CV score on each backbone (train and val objects only); the test numbers of those "
            "variants were read too while exploring them, so its choice is not blind. The rows without mixed "
            "labels or category folds show what each change does. `·`: not run for that column by design.\n")


def name(system: System) -> str:
    """The system's legend entry: its label and selection, without Markdown."""
    label = system.label.replace("`", "")
    return label if system is ZERO_SHOT else f"{label} ({system.selection})"


def bars_of(cells: dict[tuple[int, str], pd.DataFrame], ap_cache: dict) -> pd.DataFrame:
    """One row per cell whose runs logged per-object APs: ``group`` (the column's label), ``bar`` (the
    system's :func:`name`) and ``mean``, ``low``, ``high`` of :func:`cg.report.unseen_cells.interval`."""
    labels = {arch: label for label, arch in COLUMNS}
    rows = [(labels[arch], name(SYSTEMS[i]), *found) for (i, arch), runs in cells.items()
            if (found := interval(runs, ap_cache))]
    return pd.DataFrame(rows, columns=["group", "bar", "mean", "low", "high"])


def figure_of(house: dict, nested: dict, ap_cache: dict) -> dict[str, bytes]:
    """``{FIGURE: PNG}``: test mAP as bars grouped by backbone, Housekeep's split above the nested CV;
    empty when no cell has per-object APs."""
    panels = [("Housekeep's split", bars_of(house, ap_cache)),
              (f"Nested cross-validation ({FOLDS} outer folds, objects pooled)", bars_of(nested, ap_cache))]
    drawn = {bar for _, frame in panels for bar in frame["bar"]}
    if not drawn:
        return {}
    bars = [name(s) for s in SYSTEMS if name(s) in drawn]
    return {FIGURE: png(bars_figure([p for p in panels if not p[1].empty], [label for label, _ in COLUMNS], bars,
                                    "test mAP (95% bootstrap CI)", "Unseen categories: test mAP by backbone"))}


def figure_section() -> str:
    return ("## Figure\n\n"
            f"![test mAP by backbone and method, with 95% intervals]({FIGURE})\n\n"
            "Bars: the mean over test objects of each object's AP averaged over the cell's seeds (the table's mean "
            "when every seed scored the same objects, as on Housekeep's split); in the nested CV every object tested "
            "in any fold, averaged over fold seeds (pooled over objects, so folds weigh by their size, unlike the "
            "table's mean over folds). Error bars: 95 % percentile bootstrap interval of that mean over the test "
            f"objects ({RESAMPLES:,} resamples of the objects, `numpy.random.default_rng({SEED})`). It measures how "
            "much the score hangs on which objects happen to be tested, so it exists for a single seed too; it "
            "says nothing about the spread over seeds, which the tables' ± std shows (with n ≥ 2). Overlapping "
            "intervals do not decide a comparison: the paired gains above do.\n")


def confusion_of(house: dict, arch: str = "vit") -> tuple[dict[str, bytes], list[str]]:
    """``({CONFUSION: PNG}, the panels drawn)``: the top-1 room against the true room on Housekeep's split,
    summed over seeds, for zero-shot, CLIPGraphs as published and the recommended recipe on ``arch``."""
    chosen = [0, 1, SYSTEMS.index(RECOMMENDED)]
    image, drawn = confusions_png([(name(SYSTEMS[i]), house[(i, arch)]) for i in chosen if (i, arch) in house])
    return ({CONFUSION: image} if image else {}), drawn


def confusion_section(drawn: list[str]) -> str:
    return ("## Which rooms are confused (ViT-H/14, Housekeep's split)\n\n"
            f"![top-1 room against the true room]({CONFUSION})\n\n"
            f"Rows: an object's true room; columns: its top-ranked room; counts summed over seeds ({'; '.join(drawn)}), "
            "colours the share of the true room's objects, so the diagonal is Hit@1 per room.\n")


def left_out(inputs: Inputs, house: dict, nested: dict) -> str:
    """A list of the cells that left runs out for departing from the cell's command (other configurations)."""
    lines = []
    for cells, folds, where in ((house, HOUSEKEEP, "Housekeep's split"), (nested, FOLDS, "nested CV")):
        for i, arch in cells:
            left = split_cell(inputs.runs, inputs.defaults, SYSTEMS[i], arch, folds)[1]
            said = other_configurations(left, cell_recipe(SYSTEMS[i], arch, folds), FREE)
            label = next(label for label, a in COLUMNS if a == arch)
            lines += [f"- {name(SYSTEMS[i])} / {label}, {where}: {said}"] if said else []
    if not lines:
        return ""
    return ("## Other configurations\n\nRuns with a cell's method, selection, labels and backbone whose config "
            "departs elsewhere from the cell's command (e.g. a debugging run's `train.epochs`): in no number "
            "above.\n\n" + "\n".join(lines) + "\n")


def _significant(v: Versus | None) -> bool:
    return v is not None and v.test is not None and v.test.mean_diff > 0 and v.test.p < 0.05


def verdict(gains: dict, nested_gains: dict) -> str:
    """One line per system run in both protocols: its gains over zero-shot in each, and on how many
    backbones the gain is significant (two-sided p < 0.05, positive) in both."""
    lines = ["## Verdict across the two protocols\n"]
    for i, s in enumerate(SYSTEMS):
        keys = [(i, arch) for _, arch in ARCHS if (i, arch) in nested_gains and (i, arch) in gains]
        if not keys:
            continue
        both = sum(_significant(gains[k]) and _significant(nested_gains[k]) for k in keys)
        show = lambda found: " / ".join("-" if v.test is None else signed(v.test.mean_diff) for v in found)
        lines.append(f"- {s.label} ({s.selection}): gain over zero-shot on {'/'.join(a for _, a in ARCHS)}: "
                     f"Housekeep's split {show(gains[k] for k in keys)}, nested CV {show(nested_gains[k] for k in keys)}; "
                     f"significant in both on {both} of {len(keys)} backbones.")
    return "\n".join(lines) + "\n"


def _goal(label: str, value: float | None, target: float, what: str) -> str:
    if value is None:
        return f"- {label}: {what}: not run yet."
    word = f"met ({signed(value - target)} above)" if value >= target else f"missed by {target - value:.3f}"
    return f"- {label}: {what} {value:.3f} against {target:.2f}: {word}."


def goals(house: dict, nested: dict) -> str:
    """The issue's three goals, read on the recommended recipe only (a best-of-rows would pick on test)."""
    rec = SYSTEMS.index(RECOMMENDED)
    lines = ["## Goals (recommended recipe)\n"]
    for label, arch in ARCHS + ENSEMBLES:
        ours, zero = mean_std(house[(rec, arch)], "test_mAP"), mean_std(house[(0, arch)], "test_mAP")
        gain = None if ours is None or zero is None else ours[0] - zero[0]
        lines.append(_goal(f"{label}, Housekeep's split", gain, GOALS["gain"], "test mAP gain over zero-shot"))
        if arch == "vit":
            lines.append(_goal(f"{label}, Housekeep's split", None if ours is None else ours[0], GOALS["vit"], "test mAP"))
        ours_n, zero_n = mean_std(nested[(rec, arch)], "test_mAP"), mean_std(nested[(0, arch)], "test_mAP")
        gain_n = None if ours_n is None or zero_n is None else ours_n[0] - zero_n[0]
        lines.append(_goal(f"{label}, nested cross-validation", gain_n, GOALS["nested_gain"],
                           "mean test mAP gain over zero-shot"))
    lines.append("\nThe goals are per backbone (ViT-H/14, RN50, ConvNeXt-B); the ensemble lines are shown beside them.")
    return "\n".join(lines) + "\n"


def missing_cells(house: dict, nested: dict) -> list[str]:
    missing = []
    for i, s in enumerate(SYSTEMS):
        for label, arch in COLUMNS:
            if (i, arch) in house and house[(i, arch)].empty:
                missing.append(f"{s.label} ({s.selection}) / {label}, Housekeep's split: `{s.command(arch)}` "
                               "(add `seed=` values for more seeds).")
            if (i, arch) in nested and nested[(i, arch)].empty:
                missing.append(f"{s.label} ({s.selection}) / {label}, nested CV: `{s.command(arch, nested=True)}` "
                               f"for F in 0..{FOLDS - 1} (and `protocol.split.seed=S` for more fold seeds).")
    return missing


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
            "The graph's type-4 edges follow the released truth (or, with `labels=housekeep_top`, that room); "
            "their weights are the annotation soft scores.\n")
