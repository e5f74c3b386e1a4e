"""The training loop: one full-graph forward per epoch, a sampled contrastive loss, early stopping on val mAP."""
from __future__ import annotations

import copy
import functools
from collections.abc import Callable
from dataclasses import dataclass, field

import torch
from hydra.utils import instantiate
from tqdm.auto import tqdm

from cg.graph.build import KnowledgeGraph
from cg.sampling import Sampler
from cg.train.precision import autocast, lowered


@dataclass
class FitResult:
    best_epoch: int
    best_val: float
    epochs_run: int
    history: list[dict[str, float]] = field(default_factory=list)


def sampler_for(cfg, graph: KnowledgeGraph) -> Sampler:
    """The sampler of ``cfg`` (conf/sampling) over the graph's rooms and object nodes (all of them train)."""
    return instantiate(cfg)(graph.room_nodes, torch.arange(len(graph.node_object)), graph.node_room, graph.pos_weight)


def check_sampler(cfg, node_room: torch.Tensor, n_rooms: int) -> None:
    """Build the sampler of ``cfg`` over training nodes of rooms ``node_room (n,)`` (then ``n_rooms`` room nodes)
    to check its settings against them (K against the negatives there are), drawing no random number."""
    n = len(node_room)
    instantiate(cfg)(torch.arange(n, n + n_rooms), torch.arange(n), node_room, torch.ones(n))


def loss_function(cfg) -> Callable:
    """The loss of ``cfg.fn`` (conf/loss, a ``_partial_`` config) as a plain ``functools.partial``.

    Hydra's own partial re-checks its target policy on every call (~1 ms, paid every training step);
    the target was authorised when it was instantiated, so the plain partial calls the same function
    with the same arguments.
    """
    fn = instantiate(cfg.fn)
    return functools.partial(fn.func, *fn.args, **fn.keywords) if isinstance(fn, functools.partial) else fn


def adam(model: torch.nn.Module, cfg) -> torch.optim.Adam:
    """Adam with ``cfg.lr`` and ``cfg.weight_decay`` (conf/train), fused: one kernel for all parameters."""
    return torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay, fused=True)


def train_step(model, graph: KnowledgeGraph, sampler: Sampler, loss_fn: Callable, optimizer, generator,
               precision: str = "fp32") -> float:
    """One optimisation step, the forward's products in ``precision`` (``cg.train.precision``; the graph
    :func:`~cg.train.precision.lowered` to it), the loss in float32; returns the loss."""
    model.train()
    optimizer.zero_grad()
    device = graph.data.x.device  # the sampler draws on the CPU (see KnowledgeGraph.to)
    with autocast(precision, device):
        if sampler.needs_embeddings:
            z = model(graph.data)
            batch = sampler.sample(generator, z.detach()).to(device)  # it scores on z's device, draws on the CPU
        else:  # the loss reads only the sampled nodes: the network's row-wise tail computes just those
            nodes, batch = sampler.sample(generator).compact()
            z = model(graph.data, rows=nodes.to(device))
            batch = batch.to(device)
    loss = loss_fn(*batch.gather(z.float()), batch.pos_weight)
    if not torch.isfinite(loss):
        raise FloatingPointError(f"training loss became {loss.item()}; try a larger loss.temperature or a lower train.lr")
    loss.backward()
    optimizer.step()
    return loss.item()


def fit(model, graph: KnowledgeGraph, sampler: Sampler, loss_fn: Callable, optimizer, cfg,
        validate: Callable[[torch.nn.Module], float], log: Callable[[dict, int], None], generator) -> FitResult:
    """Train for ``cfg.epochs`` (stopping after ``cfg.patience`` evaluations without a better val mAP), each
    step in ``cfg.precision``.

    The model ends with the weights of its best validation epoch.
    """
    train_graph = lowered(graph, cfg.precision)
    # the untrained network is a candidate too: a model that never beats its start on val keeps it
    result = FitResult(0, validate(model), 0)
    result.history.append({"epoch": 0, "val_mAP": result.best_val})
    log({"val_mAP": result.best_val}, 0)
    best_state, stale = copy.deepcopy(model.state_dict()), 0
    progress = tqdm(range(1, cfg.epochs + 1), desc="train", disable=not cfg.progress)
    for epoch in progress:
        values = {"train_loss": train_step(model, train_graph, sampler, loss_fn, optimizer, generator, cfg.precision)}
        if epoch % cfg.eval_every == 0 or epoch == cfg.epochs:
            values["val_mAP"] = validate(model)
            progress.set_postfix(loss=f"{values['train_loss']:.3f}", val_mAP=f"{values['val_mAP']:.3f}")
            if values["val_mAP"] > result.best_val:
                result.best_val, result.best_epoch, stale = values["val_mAP"], epoch, 0
                best_state = copy.deepcopy(model.state_dict())
            else:
                stale += 1
        log(values, epoch)
        result.history.append({"epoch": epoch, **values})
        result.epochs_run = epoch
        if stale >= cfg.patience:
            break
    model.load_state_dict(best_state)
    return result


def train_for(model, graph: KnowledgeGraph, sampler: Sampler, loss_fn: Callable, optimizer, epochs: int,
              log: Callable[[dict, int], None], generator) -> None:
    """``epochs`` optimisation steps with no validation (a refit whose length was chosen elsewhere)."""
    for epoch in range(1, epochs + 1):
        log({"train_loss": train_step(model, graph, sampler, loss_fn, optimizer, generator)}, epoch)
