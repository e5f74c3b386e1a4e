"""``method=prototypes|wise|cache``: an adapter of zero-shot CLIP whose settings ``selection=`` chooses on
the train and val objects only, refitted on the selection's final objects, then scored on the test objects.

The labels of ``labels=`` are asked for the selection's objects only (``Rounds.known``); test objects'
rows are only ever queries of the final fit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from torch import Tensor

from cg.evaluate.metrics import average_precision
from cg.evaluate.results import Evaluation
from cg.features.sources import NodeFeatures
from cg.train.inference import object_scores
from cg.train.pipeline import setup
from cg.train.selection import Rounds, best, candidates


@dataclass(frozen=True)
class Labelled:
    """The nodes of the objects a selection may read labels of: node ids ``(n,)``, their objects ``(n,)``,
    targets ``(n, R)`` (their object's label), and ``room (O,)`` each object's hard label (-1: not known)."""

    nodes: Tensor
    node_object: Tensor
    targets: Tensor
    room: Tensor

    @classmethod
    def of(cls, features: NodeFeatures, object_room: Tensor, known: Tensor, source) -> Labelled:
        names = [features.objects[i] for i in known.tolist()]
        per_object = source(names, object_room[known], len(features.room_names))  # (len(known), R)
        row = torch.full((len(features.objects),), -1, dtype=torch.long)
        row[known] = torch.arange(len(known))
        nodes = torch.nonzero(row[features.node_object] >= 0).flatten()
        node_object = features.node_object[nodes]
        room = torch.full((len(features.objects),), -1, dtype=torch.long)
        room[known] = per_object.argmax(dim=1)
        return cls(nodes, node_object, per_object[row[node_object]], room)

    def subset(self, objects: Tensor) -> Labelled:
        """The same, for the nodes of ``objects`` only (a final fit's)."""
        keep = torch.isin(self.node_object, objects)
        return Labelled(self.nodes[keep], self.node_object[keep], self.targets[keep], self.room)

    def weights(self, objects: list[Tensor]) -> Tensor:
        """``(len(objects), n)``: 1 where a node's object is in that set of objects."""
        return torch.stack([torch.isin(self.node_object, o).float() for o in objects])

    def mean_ap(self, scores: Tensor, objects: Tensor) -> float:
        """mAP over ``objects`` of node ``scores (n, R)`` (averaged per object) against the known labels."""
        keep = torch.isin(self.node_object, objects)
        ids, per_object = object_scores(scores[keep], self.node_object[keep])
        truth = np.eye(scores.shape[1], dtype=bool)[self.room[ids].numpy()]
        return float(average_precision(per_object.double().numpy(), truth).mean())


def member_blocks(cfg: DictConfig, features: NodeFeatures) -> list[tuple[str, slice]]:
    """The feature columns each fit runs on: all of them (``arch.combine=concat``, one backbone), or each
    backbone's own (``mean``: the members' room probabilities are averaged)."""
    if OmegaConf.select(cfg, "arch.combine", default="concat") == "mean" and features.blocks is not None:
        return features.blocks  # cg.train.checks allowed only concat and mean
    return [(cfg.arch.name, slice(None))]


@dataclass
class Member:
    """One backbone's selection: the scores table ``(rounds, candidates)``, the chosen index, its round
    probabilities ``(rounds, n, R)`` and its test probabilities ``(q, R)``."""

    name: str
    scores: np.ndarray
    chosen: int
    rounds: Tensor
    test: Tensor


def select_member(adapter, grid: list[dict], plan: Rounds, labelled: Labelled, x: Tensor, rooms: Tensor,
                  x_test: Tensor, name: str) -> Member:
    """Score every candidate in every round, choose, refit the choice on ``plan.final``, score ``x_test``."""
    rows = x[labelled.nodes]
    settings = {key: torch.tensor([c[key] for c in grid]) for key in grid[0]}
    logits = adapter(rows, labelled.targets, rooms, labelled.weights([fit for fit, _ in plan.rounds]), settings, rows)
    scores = np.array([[labelled.mean_ap(logits[f, g], scored) for g in range(len(grid))]
                       for f, (_, scored) in enumerate(plan.rounds)])
    chosen = best(scores)
    one = {key: value[chosen:chosen + 1] for key, value in settings.items()}
    fitted = labelled.subset(plan.final)  # the final fit receives its own rows only
    final = adapter(x[fitted.nodes], fitted.targets, rooms, torch.ones(1, len(fitted.nodes)), one, x_test)[0, 0]
    return Member(name, scores, chosen, torch.softmax(logits[:, chosen], dim=2), torch.softmax(final, dim=1))


def selection_table(members: list[Member], grid: list[dict]) -> pd.DataFrame:
    """One row per (member, candidate): its settings, its score in each round, the mean, whether chosen."""
    rows = []
    for m in members:
        for g, setting in enumerate(grid):
            rows.append({"member": m.name, **setting, **{f"round_{f}": v for f, v in enumerate(m.scores[:, g])},
                         "mean": m.scores[:, g].mean(), "chosen": g == m.chosen})
    return pd.DataFrame(rows)


def selection_metrics(members: list[Member], grid: list[dict], plan: Rounds, labelled: Labelled) -> dict[str, float]:
    """The selection score of what is evaluated (the members' chosen probabilities averaged, mean over
    rounds), as ``best_val_mAP`` (and ``best_val_cv_mAP`` for cv: the sweeps' objective), and the choices."""
    mixed = torch.stack([m.rounds for m in members]).mean(dim=0)
    score = float(np.mean([labelled.mean_ap(mixed[f], scored) for f, (_, scored) in enumerate(plan.rounds)]))
    values = {"best_val_mAP": score, "selection_rounds": len(plan.rounds), "selection_candidates": len(grid)}
    if plan.cv:
        values["best_val_cv_mAP"] = score
    for m in members:
        prefix = "chosen_" if len(members) == 1 else f"chosen_{m.name}_"
        values.update({f"{prefix}{key}": value for key, value in grid[m.chosen].items()})
    return values


def prepare_adapter(cfg: DictConfig):
    """Read the features, plan the selection and ask for the labels it may see (before the run exists); the job
    selects, refits and evaluates ``cfg.method.adapter`` over the grid ``cfg.method.search``."""
    s = setup(cfg)
    plan = instantiate(cfg.selection)(s.split, s.features.node_object, s.features.objects)
    labelled = Labelled.of(s.features, s.object_room, plan.known, instantiate(cfg.labels))
    adapter = instantiate(cfg.method.adapter)
    grid = candidates(OmegaConf.to_container(cfg.method.search, resolve=True))
    x_test, test_object = s.queries(s.split.test, "nodes")

    def job(tracker) -> Evaluation:
        tracker.set_tags(s.tags())
        members = [select_member(adapter, grid, plan, labelled, s.features.x[:, cols], s.features.rooms[:, cols],
                                 x_test[:, cols], name) for name, cols in member_blocks(cfg, s.features)]
        tracker.log_metrics(selection_metrics(members, grid, plan, labelled))
        tracker.log_table(selection_table(members, grid), "selection.csv")
        objects, scores = object_scores(torch.stack([m.test for m in members]).mean(dim=0), test_object)
        names = [s.features.objects[i] for i in objects.tolist()]
        tracker.log_table(pd.DataFrame(scores.numpy(), index=names, columns=s.features.room_names),
                          "test_affinity.csv", index=True)
        return s.evaluate(objects, scores, cfg.evaluate.ties)

    return job
