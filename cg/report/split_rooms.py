"""The rooms of each part of a split, from the runs' ``cg.split.rooms.<part>`` tags (``room:count,...``):
whether the objects a selection reads have the test objects' mix of rooms."""
from __future__ import annotations

import pandas as pd

from cg.report.markdown import table

PARTS = ("train", "val", "test")
SPLIT_KEYS = ("params.protocol.split.seed", "params.protocol.split.fold")  # which split a run of the folds had


def split_counts(runs: pd.DataFrame) -> list[dict[str, dict[str, int]]]:
    """``{part: {room: objects}}`` of each split among ``runs`` (one per fold seed and fold), in the order
    first seen; runs without the tags are skipped."""
    columns = [f"tags.cg.split.rooms.{part}" for part in PARTS]
    if runs.empty or any(c not in runs for c in columns):
        return []
    tagged = runs.dropna(subset=columns)
    distinct = tagged.drop_duplicates([k for k in SPLIT_KEYS if k in tagged] or columns)[columns]
    return [{part: _parse(value) for part, value in zip(PARTS, row)} for row in distinct.itertuples(index=False)]


def _parse(value: str) -> dict[str, int]:
    return {room: int(n) for room, n in (pair.rsplit(":", 1) for pair in value.split(","))}


def selection_vs_test(split: dict[str, dict[str, int]]) -> tuple[pd.Series, pd.Series]:
    """The shares of the rooms among the train and val objects and among the test objects ``(R,)`` each."""
    known = pd.Series(split["train"]) + pd.Series(split["val"])
    test = pd.Series(split["test"])
    return known / known.sum(), test / test.sum()


def total_variation(p: pd.Series, q: pd.Series) -> float:
    """``0.5 * sum |p - q|`` of two distributions over the same rooms: 0 the same mix, 1 no room in common."""
    return float(0.5 * (p - q).abs().sum())


def section(housekeep: pd.DataFrame, nested: pd.DataFrame) -> str:
    """The Housekeep split's rooms per part, and how far its selection objects' mix of rooms is from its test
    objects' against the nested cross-validation's folds."""
    splits = split_counts(housekeep)
    if not splits:
        return ""
    (split, *_) = splits
    rows = [{"room": room, **{part: split[part][room] for part in PARTS}} for room in split["test"]]
    rows.append({"room": "all", **{part: sum(split[part].values()) for part in PARTS}})
    known, test = selection_vs_test(split)
    lines = [f"Total variation distance between the rooms of the selection objects (train and val) and those of "
             f"the test objects: {total_variation(known, test):.2f} on Housekeep's split"]
    folds = [total_variation(*selection_vs_test(s)) for s in split_counts(nested)]
    if folds:
        lines[0] += (f", {sum(folds) / len(folds):.2f} on average over the nested cross-validation's {len(folds)} "
                     f"splits ({min(folds):.2f} to {max(folds):.2f})")
    top_known, top_test = known.nlargest(2).index, test.nlargest(2).index
    lines.append(f"The two rooms with the most train and val objects ({', '.join(top_known)}) hold "
                 f"{known[top_known].sum():.0%} of them and {test[top_known].sum():.0%} of the test objects; the two "
                 f"with the most test objects ({', '.join(top_test)}) hold {test[top_test].sum():.0%} of them and "
                 f"{known[top_test].sum():.0%} of the train and val objects")
    return ("## The split's rooms\n\nObjects per room (released ground truth) in each part of Housekeep's split, "
            "from the runs' `cg.split.rooms.*` tags.\n\n" + table(rows) + "\n" + ". ".join(lines) + ". Both "
            "selections score settings on the train and val objects only; where those hold another mix of rooms "
            "than the test objects, as here, a selection score need not predict the test mAP, and the nested "
            "cross-validation's random folds, whose mixes differ less, can disagree with this split.\n")
