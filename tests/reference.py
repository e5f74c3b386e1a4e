"""Reference values computed from the raw mirror files with plain numpy / scikit-learn, none of cg's logic:
what a test compares the harness with. (The ground-truth dict is a pickle: it is read with the project's
restricted unpickler, the only safe way to open it.)"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import yaml
from sklearn.metrics import average_precision_score

from cg.data.safe_pickle import load_pickled_npy


def names(mirror: Path, rel_path: str) -> list[str]:
    return (mirror / rel_path).read_text(encoding="utf-8").splitlines()


def objects(mirror: Path) -> list[str]:
    return names(mirror, "clipgraphs/objects.txt")


def rooms(mirror: Path) -> list[str]:
    return names(mirror, "clipgraphs/rooms.txt")


def true_room(mirror: Path) -> dict[str, str]:
    """object -> its room, from ``all_obj_rel.npy`` (room -> objects)."""
    raw = load_pickled_npy(mirror / "clipgraphs" / "all_obj_rel.npy")
    return {obj: room for room, members in raw.items() for obj in members}


def split(mirror: Path) -> dict[str, list[str]]:
    """Housekeep's object split, as the yaml file lists it."""
    return yaml.safe_load((mirror / "housekeep" / "amt_data" / "splits.yaml").read_text())["objects"]


def embeddings(mirror: Path, model: str) -> tuple[np.ndarray, np.ndarray]:
    """(object rows in objects.txt order, room rows in rooms.txt order) of a released embedding file, float64."""
    folder = mirror / "clipgraphs" / "input_embeddings"
    load = lambda name: torch.load(folder / name, map_location="cpu", weights_only=True).double().numpy()
    return load(f"all_objs_{model}.pt"), load(f"room_{model}.pt")


def truth_matrix(mirror: Path, names_: list[str]) -> np.ndarray:
    """``(len(names_), R)`` bool: each object's true room."""
    room_of, room_names = true_room(mirror), rooms(mirror)
    truth = np.zeros((len(names_), len(room_names)), dtype=bool)
    for i, name in enumerate(names_):
        truth[i, room_names.index(room_of[name])] = True
    return truth


def ranking_metrics(scores: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """mAP (scikit-learn's AP per row) and Hit@1/3/5 for rows without ties at the true room."""
    ap = [average_precision_score(t, s) for s, t in zip(scores, truth)]
    true_score = scores[truth][:, None]
    assert ((scores == true_score).sum(axis=1) == 1).all(), "a tie at the true room: Hit@k needs a tie policy"
    rank = 1 + (scores > true_score).sum(axis=1)
    return {"mAP": float(np.mean(ap)), **{f"hit{k}": float(np.mean(rank <= k)) for k in (1, 3, 5)}}


def cosine(queries: np.ndarray, rooms_: np.ndarray) -> np.ndarray:
    q = queries / np.linalg.norm(queries, axis=1, keepdims=True)
    r = rooms_ / np.linalg.norm(rooms_, axis=1, keepdims=True)
    return q @ r.T


def text_zero_shot(mirror: Path, model: str, names_: list[str]) -> dict[str, float]:
    """Cosine of each named object's text embedding to every room's, scored against the released truth."""
    object_rows, room_rows = embeddings(mirror, model)
    all_names = objects(mirror)
    scores = cosine(object_rows[[all_names.index(n) for n in names_]], room_rows)
    return ranking_metrics(scores, truth_matrix(mirror, names_))
