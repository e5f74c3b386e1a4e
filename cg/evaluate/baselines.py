"""Fixed object-room scores that need no training: the paper's Table I, Table V's GPT-3 row, Housekeep's matrices.

Each score source is built by Hydra from ``conf/encoder/<name>.yaml`` and returns a ``ScoreTable``;
``prepare_baseline`` evaluates it against the released ground truth through the same path as every
trained model.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from hydra.utils import instantiate
from omegaconf import DictConfig

from cg import data
from cg.evaluate.results import Evaluation, evaluate
from cg.evaluate.scores import cosine_scores, ranking_scores


@dataclass
class ScoreTable:
    """Scores ``(N, R)`` for ``objects`` (a subset of ``data.objects()``) over ``data.rooms()``."""

    objects: list[str]
    scores: np.ndarray
    notes: list[str] = field(default_factory=list)


@dataclass
class TextEmbeddingScores:
    """Cosine similarity of the released object-name and room-name embeddings (Table I)."""

    embeddings: str

    def __call__(self) -> ScoreTable:
        objects, rooms = data.text_embeddings(self.embeddings)
        notes = []
        zero = int((objects.abs().sum(dim=1) == 0).sum())
        if zero:
            notes.append(f"{zero} object embeddings are all zeros: their 17 rooms tie (see the tie policy)")
        return ScoreTable(data.objects(), cosine_scores(objects, rooms).numpy(), notes)


@dataclass
class GptRankingScores:
    """GPT-3's room rankings (Table V), for the objects the released outputs cover."""

    def __call__(self) -> ScoreTable:
        predictions = data.gpt3_predictions()
        rooms = data.rooms()
        objects = [o for o in data.objects() if o in predictions.rankings]
        rankings = [[rooms.index(r) for r in predictions.rankings[o]] for o in objects]
        notes = [f"GPT-3 outputs cover {len(objects)} of {len(data.objects())} objects", *predictions.repairs]
        return ScoreTable(objects, ranking_scores(rankings, len(rooms)), notes)


@dataclass
class HousekeepMatrixScores:
    """One of Housekeep's published object-room score matrices (GloVe-CM, RoBERTa-CM, ZS-MLM)."""

    name: str

    def __call__(self) -> ScoreTable:
        table = data.housekeep_scores(self.name)
        notes = [f"dropped rooms not in the 17: {', '.join(table.dropped_rooms)}"] if table.dropped_rooms else []
        return ScoreTable(data.objects(), np.asarray(table.scores, dtype=np.float64), notes)


def evaluate_table(table: ScoreTable, ties: str) -> Evaluation:
    """Evaluate a score table on the objects it covers."""
    all_objects = data.objects()
    rows = [all_objects.index(o) for o in table.objects]
    truth = data.ground_truth_matrix()[rows]
    return evaluate(table.scores, truth, table.objects, data.rooms(), ties, table.notes)


def prepare_baseline(cfg: DictConfig) -> Callable[[object], Evaluation]:
    """``method=baseline``: the scores of ``cfg.encoder.source`` (read before the run exists), evaluated in
    the run; nothing is trained."""
    table = instantiate(cfg.encoder.source)()
    return lambda tracker: evaluate_table(table, cfg.evaluate.ties)
