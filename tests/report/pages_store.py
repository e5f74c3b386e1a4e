"""The tiny MLflow store every report page test reads: runs whose metrics and per-object APs the tests chose
(the numbers the pages must show are computed from these constants), and helpers to read a page's cells."""
import numpy as np
import pandas as pd
from mlflow.tracking import MlflowClient

from cg.report.__main__ import main
from tests.conftest import new_store

OBJECTS = ["apple", "bowl", "cup", "drill", "fork", "glass", "hammer", "iron"]
AP = {  # Table I baselines on all eight objects; rn50 has the best mAP, so it must be picked, not typed
    "convnext": [0.5, 0.5, 1.0, 0.25, 0.2, 0.5, 1.0, 0.1],
    "vit": [1.0, 0.5, 0.5, 0.25, 0.5, 1.0, 0.2, 0.3],
    "rn50": [1.0, 1.0, 0.5, 0.5, 1.0, 0.25, 0.5, 0.4],
    "roberta": [0.5, 0.25, 1.0, 0.2, 0.25, 0.2, 0.1, 0.6],
    "glove": [0.1, 0.2, 0.05, 0.15, 0.3, 0.02, 0.07, 0.01],
}
GPT3 = {"apple": 1.0, "cup": 0.5, "fork": 0.33, "hammer": 0.25, "iron": 0.5}
TEST_OBJECTS = ["fork", "glass", "hammer", "iron", "cup", "bowl"]  # the unseen split's test objects
GCN_VIT = [[1.0, 0.5, 1.0, 0.5, 0.25, 1.0], [1.0, 1.0, 0.5, 0.5, 0.5, 0.33], [0.5, 1.0, 1.0, 1.0, 0.25, 0.5]]
ZERO_VIT = [0.5, 0.2, 0.25, 0.5, 1.0, 0.1]
PAPER = {"method": "clipgraphs", "arch": "vit", "features": "released_text", "protocol": "unseen", "inference": "nodes",
         "edges": "paper", "model": "gcn", "loss": "clipgraphs", "sampling": "room_anchor",
         "loss.temperature": "0.1", "loss.fn.temperature": "0.1", "sampling.k": "10", "selection": "val", "labels": "released",
         "protocol.split.folds": "None"}
GRID = [  # (loss, model, test mAP, val mAP) of a 2 x 2 "+ablation=full" grid, edges=binary throughout;
    # the best by val (triplet, gcn) is not the best by test (clipgraphs, mlp): the report must pick by val
    ("clipgraphs", "gcn", 0.2, 0.5), ("clipgraphs", "mlp", 0.7, 0.3), ("triplet", "gcn", 0.6, 0.8), ("triplet", "mlp", 0.3, 0.4),
]
TRIALS = [  # (trial, T, K, val mAP, test mAP): trial 1 is rerun below, trial 2 is the best by val, 0 and 4 by test
    ("0", "0.01", "5", 0.40, 0.99), ("1", "0.03", "20", 0.50, 0.2), ("2", "0.3", "40", 0.70, 0.3),
    ("3", "1.0", "10", 0.60, 0.25), ("4", "0.1", "10", 0.45, 0.99),
]


def csv(objects, ap):
    frame = pd.DataFrame({"object": objects, "true_room": "kitchen", "top_room": "kitchen", "ap": ap, "rank_best": 1,
                          "rank_worst": 1, "hit1": 1.0, "hit3": 1.0, "hit5": 1.0, "rr": 1.0})
    return frame.to_csv(index=False)


def log_run(client, exp, params, metrics, per_object=None, command="python -m cg.run", tags=None):
    run_id = client.create_run(exp, tags={"cg.role": "job", "cg.command": command, "cg.commit": "abc123", **(tags or {})}).info.run_id
    for key, value in params.items():
        client.log_param(run_id, key, value)
    if per_object is not None:
        objects, ap = per_object
        client.log_text(run_id, csv(objects, ap), "test_per_object.csv")
        metrics = {"test_mAP": float(np.mean(ap)), "test_n_objects": len(objects), **metrics}
    for key, value in metrics.items():
        client.log_metric(run_id, key, value)
    client.set_terminated(run_id, "FINISHED")
    return run_id


def log_confusion(client, run_id, counts, rooms):
    """The ``test_confusion.csv`` artifact of a run: top-1 ``counts`` (R, R), rows the true ``rooms``."""
    frame = pd.DataFrame(counts, index=pd.Index(rooms, name="true room"), columns=rooms)
    client.log_text(run_id, frame.to_csv(), "test_confusion.csv")


def parent(client, exp, command, role="parent"):
    return client.create_run(exp, tags={"cg.role": role, "cg.command": command, "cg.commit": "abc123"}).info.run_id


def fill(client, exp):
    for enc, ap in AP.items():
        log_run(client, exp, {"method": "baseline", "encoder": enc, "seed": "0"}, {"test_hit1": 0.25}, (OBJECTS, ap))
    log_run(client, exp, {"method": "baseline", "encoder": "gpt3", "seed": "0"}, {}, (list(GPT3), list(GPT3.values())))
    grid = parent(client, exp, "python -m cg.run -m model=gcn seed=0,1,2")
    for seed, ap in enumerate(GCN_VIT):
        log_run(client, exp, {**PAPER, "seed": str(seed)}, {"best_val_mAP": 0.6 + seed / 100, "test_hit1": 0.5},
                (TEST_OBJECTS, ap), tags={"mlflow.parentRunId": grid})
    # rn50 has the better test mAP but the worse val mAP: Table V's text row must pick vit (chosen on val)
    log_run(client, exp, {**PAPER, "arch": "rn50", "seed": "0"}, {"best_val_mAP": 0.3}, (TEST_OBJECTS, [1.0] * 6))
    log_run(client, exp, {**PAPER, "method": "zero_shot", "seed": "0"}, {}, (TEST_OBJECTS, ZERO_VIT))
    # the newest run at the paper's choices is a short debugging run: no paper cell or default row may take it
    log_run(client, exp, {**PAPER, "train.epochs": "20", "seed": "0"}, {"best_val_mAP": 0.99, "test_hit1": 0.0},
            (TEST_OBJECTS, [0.01] * 6))
    log_run(client, exp, {"method": "baseline", "encoder": "rn50", "seed": "0", "evaluate.ties": "optimistic"},
            {"test_hit1": 1.0}, (OBJECTS, [0.99] * 8))
    loss = parent(client, exp, "python -m cg.run -m +ablation=loss")
    for seed, value in enumerate([0.3, 0.5]):
        log_run(client, exp, {**PAPER, "loss": "infonce", "seed": str(seed)},
                {"test_mAP": value, "test_hit1": value / 2, "best_val_mAP": value}, tags={"mlflow.parentRunId": loss})
    log_run(client, exp, {**PAPER, "sampling.k": "32", "seed": "0"}, {"test_mAP": 0.8, "test_hit1": 0.4, "best_val_mAP": 0.7})
    # a T ablation run logs the loss's own copy of T too (loss.fn.temperature: ${..temperature}): the same axis
    log_run(client, exp, {**PAPER, "loss.temperature": "0.5", "loss.fn.temperature": "0.5", "seed": "0"},
            {"test_mAP": 0.35, "test_hit1": 0.2, "best_val_mAP": 0.6})
    full = parent(client, exp, "python -m cg.run -m +ablation=full hydra/launcher=parallel")
    for loss_name, model, test, val in GRID:
        log_run(client, exp, {**PAPER, "edges": "binary", "loss": loss_name, "model": model, "seed": "0", "ablation": "full"},
                {"test_mAP": test, "best_val_mAP": val}, tags={"mlflow.parentRunId": full})
    client.set_terminated(full, "FINISHED", end_time=client.get_run(full).info.start_time + 120_000)
    # a grid cell rerun with fewer epochs: the best val mAP of all, but not the grid's recipe
    log_run(client, exp, {**PAPER, "edges": "binary", "loss": "triplet", "model": "gcn", "seed": "1", "ablation": "full",
                          "train.epochs": "10"}, {"test_mAP": 0.05, "best_val_mAP": 0.95})
    # Table II's ConvNeXt cell, then a newer run with another tie policy that must not replace it
    image = {"method": "zero_shot", "arch": "convnext", "features": "images", "protocol": "seen", "inference": "nodes"}
    log_run(client, exp, {**image, "seed": "0"}, {}, (TEST_OBJECTS, [0.6] * 6))
    log_run(client, exp, {**image, "seed": "0", "evaluate.ties": "pessimistic"}, {}, (TEST_OBJECTS, [0.1] * 6))
    # Table II's RN50 cell from a store a random-init encoder wrote (features.source.store cannot change a config)
    log_run(client, exp, {**image, "arch": "rn50", "seed": "0", "features.source.store": "/tmp/generated.safetensors"},
            {}, (TEST_OBJECTS, [0.3] * 6), tags={"cg.features.random_init": "true"})
    study = parent(client, exp, "python -m cg.sweep sweeps/tk.yaml", role="sweep")
    client.log_text(study, "params:\n  loss.temperature: {type: float}\n  sampling.k: {type: int}\n", "sweep.yaml")
    for trial, t, k, val, test in TRIALS + [("1", "0.03", "20", 0.55, 0.2)]:
        # trial 4 sits at the paper setting with a huge test mAP: sweep trials must never fill paper cells
        log_run(client, exp, {**PAPER, "loss.temperature": t, "sampling.k": k, "seed": "0",
                              "sweep.study": "tk", "sweep.trial": trial},
                {"best_val_mAP": val, "test_mAP": test},
                tags={"mlflow.parentRunId": study, "cg.role": "trial", "sweep.study": "tk", "sweep.trial": trial})


def build(empty_store, root, copies: int = 2) -> list:
    """The store filled, and the pages written ``copies`` times from it (into ``root/a``, ``root/b``, ...)."""
    uri = new_store(empty_store, root / "mlflow.db")
    client = MlflowClient(uri)
    fill(client, client.create_experiment("clipgraphs", artifact_location=(root / "artifacts").as_uri()))
    folders = [root / name for name in "ab"[:copies]]
    for out in folders:
        main(["--out", str(out), "--tracking-uri", uri])
    return folders


def cells(page, starts):
    """The cells of the first table row whose first cell starts with ``starts``."""
    line = next(line for line in page.splitlines() if line.startswith("| " + starts))
    return [c.strip() for c in line.strip().strip("|").split("|")]


def column(page, header_starts, row_starts, name):
    header = cells(page, header_starts)
    return cells(page, row_starts)[header.index(name)]
