"""What a training run leaves in MLflow besides metrics: checkpoint, affinity matrix, t-SNE figure."""
from __future__ import annotations

from pathlib import Path

import pandas as pd
import torch
from omegaconf import OmegaConf

from cg.evaluate.tsne import tsne
from cg.predict import BUNDLE
from cg.tracking.mlflow_run import config_text
from cg.train.inference import room_embeddings


def tsne_figure(embeddings: torch.Tensor, rooms: torch.Tensor, room_names: list[str], n_objects: int):
    """2-D t-SNE of node embeddings ``(n, D)`` coloured by room ``(n,)``; the last rows are the rooms (stars).
    Drawn without pyplot, as the evaluation's figures are: nothing to close, and no pyplot import per run."""
    from matplotlib import colormaps

    from cg.evaluate.figures import new_figure  # matplotlib (~0.5 s): only for a run that draws

    perplexity = min(30.0, max(2.0, (len(embeddings) - 1) / 3))
    points = tsne(embeddings, perplexity).numpy()
    figure = new_figure(8, 7)
    axes = figure.subplots()
    cmap = colormaps["tab20"]
    for r, name in enumerate(room_names):
        mask = (rooms == r).numpy()
        mask_obj, mask_room = mask.copy(), mask.copy()
        mask_obj[n_objects:], mask_room[:n_objects] = False, False
        axes.scatter(*points[mask_obj].T, s=8, color=cmap(r % 20), label=name)
        axes.scatter(*points[mask_room].T, s=160, marker="*", color=cmap(r % 20), edgecolors="black")
    axes.set_title("Node embeddings after training (t-SNE); stars are rooms")
    axes.legend(fontsize=7, markerscale=1.5, loc="best", ncol=2)
    figure.tight_layout()
    return figure


def predictor_bundle(cfg, model, rooms: torch.Tensor, features) -> dict:
    """Everything ``python -m cg.predict`` needs, loadable with ``torch.load(weights_only=True)``: the weights,
    the network's config, the room embeddings ``(R, D)``, the objects' text features ``(O, d)`` the run was
    given (a query for a known name needs no CLIP model) and the run's resolved config (passwords masked)."""
    return {"state_dict": model.state_dict(), "net": OmegaConf.to_container(cfg.model.net, resolve=True),
            "rooms": rooms, "room_names": list(features.room_names), "objects": list(features.objects),
            "object_text": features.object_text, "config": config_text(cfg)}


def log_training_artifacts(tracker, cfg, model, graph, setup, objects: torch.Tensor, scores: torch.Tensor) -> None:
    """Checkpoint (state dict), predictor bundle, test affinity matrix (CSV) and, if asked, the t-SNE PNG."""
    names = [setup.features.objects[i] for i in objects.tolist()]
    tracker.log_table(pd.DataFrame(scores.numpy(), index=names, columns=setup.features.room_names),
                      "test_affinity.csv", index=True)
    rooms = room_embeddings(model, graph, cfg.inference.rooms)
    with tracker.artifact_dir() as tmp:
        torch.save(model.state_dict(), Path(tmp) / "model.pt")
        torch.save(predictor_bundle(cfg, model, rooms, setup.features), Path(tmp) / BUNDLE)
        tracker.log_dir(Path(tmp), None)
    if cfg.train.tsne:
        n = len(graph.node_object)
        embeddings = graph_embeddings(model, graph)
        rooms = torch.cat([graph.node_room, torch.arange(len(graph.room_nodes))])
        figure = tsne_figure(embeddings, rooms, setup.features.room_names, n)
        tracker.log_figure(figure, "tsne.png")


@torch.no_grad()
def graph_embeddings(model, graph) -> torch.Tensor:
    """Embeddings ``(n + R, D)`` of every node of the training graph."""
    model.eval()
    return model(graph.data)
