"""``selection=cv`` for the trained graph models: the training length is chosen by k folds over the train
and val objects, then one model is trained that long on all of them.

Each fold trains a model on the graph of its fitted objects for ``train.epochs`` (no early stopping),
scoring the objects left out every ``train.eval_every`` epochs; the epoch with the best mean over folds
wins (the untrained model, epoch 0, is a candidate; ties go to the earliest). Test objects are never in
a fold's graph nor scored by it.
"""
from __future__ import annotations

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from cg.train.loop import train_for
from cg.train.selection import Rounds, best
from cg.train.trainer import Trainer, make_graph, nodes_of


def fold_curves(cfg: DictConfig, s, plan: Rounds, generator: torch.Generator) -> tuple[list[int], np.ndarray]:
    """(the evaluated epochs, held-out mAP ``(folds, epochs)``) of one model per fold of ``plan``."""
    no_stop = OmegaConf.merge(cfg.train, {"patience": cfg.train.epochs + 1, "progress": False})
    curves, epochs = [], None
    for fitted, scored in plan.rounds:
        trainer = Trainer(cfg, s, make_graph(cfg, s, generator, nodes_of(s, fitted)))
        result = trainer.fit(nodes_of(s, scored), no_stop, lambda values, step: None, generator)
        evaluated = [(h["epoch"], h["val_mAP"]) for h in result.history if "val_mAP" in h]
        epochs = [e for e, _ in evaluated]
        curves.append([v for _, v in evaluated])
    return epochs, np.array(curves)


def cross_validated(cfg: DictConfig, s, plan: Rounds, tracker, generator: torch.Generator) -> Trainer:
    """Choose the epoch by the folds of ``plan``, then train on ``plan.final`` for that many epochs.

    Logs the mean held-out curve as ``val_mAP`` (step: epoch), and ``best_epoch``, ``best_val_mAP`` and
    ``best_val_cv_mAP`` (its mean held-out mAP)."""
    epochs, curves = fold_curves(cfg, s, plan, generator)
    mean = curves.mean(axis=0)
    for epoch, value in zip(epochs, mean):
        tracker.log_metrics({"val_mAP": float(value)}, epoch)
    chosen = best(curves)  # the best mean over folds; the earliest epoch among ties
    best_epoch, score = epochs[chosen], float(mean[chosen])
    tracker.log_metrics({"best_epoch": best_epoch, "best_val_mAP": score, "best_val_cv_mAP": score,
                         "epochs_run": best_epoch, "selection_rounds": len(plan.rounds)})
    trainer = Trainer(cfg, s, make_graph(cfg, s, generator, nodes_of(s, plan.final)))
    train_for(trainer.model, trainer.graph, trainer.sampler, trainer.loss, trainer.optimizer, best_epoch,
              tracker.log_metrics, generator)
    return trainer
