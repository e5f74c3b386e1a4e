"""Every page from one tiny MLflow store whose metrics and per-object APs the test chose.

The significance numbers are recomputed here from the same arrays with scipy and numpy directly.
"""
import numpy as np
import pandas as pd
import pytest
from mlflow.tracking import MlflowClient
from scipy.stats import wilcoxon

from cg.report.__main__ import main
from cg.report.markdown import provenance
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


@pytest.fixture(scope="module")
def reports(empty_store, tmp_path_factory):
    root = tmp_path_factory.mktemp("store")
    uri = new_store(empty_store, root / "mlflow.db")
    client = MlflowClient(uri)
    fill(client, client.create_experiment("clipgraphs", artifact_location=(root / "artifacts").as_uri()))
    first, second = root / "a", root / "b"
    for out in (first, second):
        main(["--out", str(out), "--tracking-uri", uri])
    return first, second


def cells(page, starts):
    """The cells of the first table row whose first cell starts with ``starts``."""
    line = next(line for line in page.splitlines() if line.startswith("| " + starts))
    return [c.strip() for c in line.strip().strip("|").split("|")]


def column(page, header_starts, row_starts, name):
    header = cells(page, header_starts)
    return cells(page, row_starts)[header.index(name)]


def test_table1_mean_and_delta(reports):
    page = (reports[0] / "baselines.md").read_text()
    rn50 = cells(page, "RN50")
    assert rn50[:4] == ["RN50", f"{np.mean(AP['rn50']):.3f}", "0.453", f"{np.mean(AP['rn50']) - 0.453:+.3f}"]


def test_table5_picks_the_best_language_encoder_and_labels_text_runs(reports):
    page = (reports[0] / "comparison.md").read_text()
    best = cells(page, "Best language encoder")
    assert best[0] == "Best language encoder [Table I]: RN50"
    assert best[1] == f"{np.mean(AP['rn50']):.3f}"
    ours = cells(page, "CLIPGraphs on text features")
    assert ours[0] == "CLIPGraphs on text features, unseen categories, ViT-H/14 (NOT comparable)"
    seeds = [np.mean(ap) for ap in GCN_VIT]
    assert ours[1] == f"{np.mean(seeds):.3f} ± {np.std(seeds, ddof=1):.3f} (n=3)"
    assert ours[2] == "-" and ours[3] == "-"  # no paper value to compare a text-feature row with
    assert "not run: needs image features" in cells(page, "Our [GCN-CLIP]")[-1]


def test_sweep_trials_stay_out_of_paper_cells(reports):
    unseen = (reports[0] / "unseen.md").read_text()
    seeds = [np.mean(ap) for ap in GCN_VIT]
    assert column(unseen, "method", "CLIPGraphs as published", "ViT-H/14") == \
        f"{np.mean(seeds):.3f} ± {np.std(seeds, ddof=1):.3f} (n=3)"


def test_ablation_rows(reports):
    page = (reports[0] / "ablations.md").read_text()
    loss = page.split("## Loss")[1].split("##")[0]
    seeds = [np.mean(ap) for ap in GCN_VIT]
    assert cells(loss, "infonce") == ["infonce", "0.400 ± 0.141 (n=2)", f"{0.4 - np.mean(seeds):+.3f}",
                                      "0.200 ± 0.071 (n=2)", "0.400 ± 0.141 (n=2)"]
    assert cells(loss, "clipgraphs (default)")[1] == f"{np.mean(seeds):.3f} ± {np.std(seeds, ddof=1):.3f} (n=3)"
    assert "1 run with the paper's other choices ran another configuration and is left out (the newest: " \
        "`train.epochs=20` (recipe: 300)" in loss  # the debugging run, named and kept out of the default row
    k = page.split("## K")[1].split("##")[0]
    assert [c[0] for c in (cells(k, "10"), cells(k, "32"))] == ["10 (default)", "32"]
    assert cells(k, "32")[1] == "0.800"  # one seed: its value, no ± 0.000 (n=1)
    t = page.split("## T: temperature")[1].split("##")[0]
    assert cells(t, "0.5")[1] == "0.350"
    assert "![K: negatives per sample: mAP against sampling.k](ablation_sampling_k.png)" in k
    assert (reports[0] / "ablation_sampling_k.png").read_bytes().startswith(b"\x89PNG")
    missing = page.split("## Missing cells")[1]
    model_line = next(line for line in missing.splitlines() if line.startswith("- Model:"))
    assert "`gat`" in model_line and "`gcn`" not in model_line and "python -m cg.run -m model=" in model_line
    loss_line = next(line for line in missing.splitlines() if line.startswith("- Loss:"))
    assert "`triplet`" in loss_line and "`infonce`" not in loss_line


def test_full_grid_means_per_axis_best_by_val_and_wall_time(reports):
    page = (reports[0] / "ablations.md").read_text()
    grid = page.split("## The full grid")[1].split("## Wall time")[0]
    loss = grid.split("### `loss`")[1].split("###")[0]
    assert cells(loss, "triplet") == ["triplet", "2", "0.450 ± 0.212 (n=2)", "0.600 ± 0.283 (n=2)"]
    model = grid.split("### `model`")[1].split("Best")[0]
    assert cells(model, "mlp") == ["mlp", "2", "0.500 ± 0.283 (n=2)", "0.350 ± 0.071 (n=2)"]
    assert cells(loss, "clipgraphs") == ["clipgraphs", "2", "0.450 ± 0.354 (n=2)", "0.400 ± 0.141 (n=2)"]
    assert "Best configuration by val mAP: `loss=triplet edges=binary sampling=room_anchor model=gcn`" in grid
    assert "val mAP 0.800, test mAP 0.600" in grid
    assert "![the full grid as heatmaps](ablation_full_grid.png)" in grid
    assert (reports[0] / "ablation_full_grid.png").read_bytes().startswith(b"\x89PNG")
    wall = page.split("## Wall time of the grids")[1]
    assert cells(wall, "`python -m cg.run -m +ablation=full")[1:] == ["4", "2.0 min", "30.0 s"]


def test_provenance_shows_the_multirun_command(reports):
    page = (reports[0] / "ablations.md").read_text()
    assert "- `python -m cg.run -m +ablation=loss`: parent run, 2 of its runs used here" in page
    assert "- `python -m cg.run`: 2 runs" in page
    assert "- `python -m cg.sweep sweeps/tk.yaml`: parent run, 5 of its runs used here" in (reports[0] / "sweeps.md").read_text()


def test_sweep_table_and_figure(reports):
    page = (reports[0] / "sweeps.md").read_text()
    row = cells(page, "tk")
    header = cells(page, "study")
    got = dict(zip(header, row))
    assert got["finished trials"] == "5" and got["best val mAP"] == "0.700" and got["best trial"] == "2"
    assert got["its test mAP"] == "0.300"
    assert got["best params"] == "`loss.temperature=0.3`, `sampling.k=40`"  # the study's search space, from sweep.yaml
    assert got["pruned trials"] == "0"
    for kind in ("history", "contour"):
        assert f"![tk: {kind}](sweep_tk_{kind}.png)" in page
        png = (reports[0] / f"sweep_tk_{kind}.png").read_bytes()
        assert png.startswith(b"\x89PNG") and b"matplotlib" not in png


def bootstrap(diff, resamples=10_000, seed=0):
    rng = np.random.default_rng(seed)
    means = np.array([diff[i].mean() for i in rng.integers(0, len(diff), size=(resamples, len(diff)))])
    return np.percentile(means, [2.5, 97.5])


def signed(x):
    return f"{x:+.3f}".replace("-0.000", "+0.000")  # the page never shows a negative zero


def expected(a: pd.Series, b: pd.Series) -> dict:
    """The cells a row must hold: pairs by object name, in name order (the bootstrap depends on the order)."""
    common = sorted(set(a.index) & set(b.index))
    diff = a[common].to_numpy() - b[common].to_numpy()
    result = wilcoxon(diff, alternative="two-sided")
    low, high = bootstrap(diff)
    return {"n pairs": str(len(diff)), "Δ = A − B": signed(diff.mean()), "95% CI of Δ": f"[{signed(low)}, {signed(high)}]",
            "W": f"{result.statistic:.1f}", "p": f"{result.pvalue:.3g}", "test": "Wilcoxon signed-rank, two-sided"}


def significance_row(page, a, b):
    header = cells(page, "hypothesis")
    for line in page.splitlines():
        row = dict(zip(header, [c.strip() for c in line.strip().strip("|").split("|")]))
        if row.get("A") == a and row.get("B") == b:
            return row
    raise AssertionError(f"no row {a} vs {b}")


def test_significance_against_scipy(reports):
    page = (reports[0] / "significance.md").read_text()
    table1 = {enc: pd.Series(ap, index=OBJECTS) for enc, ap in AP.items()}
    h1 = significance_row(page, "CLIP text, best of Table I: RN50", "RoBERTa")
    want = expected(table1["rn50"], table1["roberta"])
    assert {k: h1[k] for k in want} == want
    ours = pd.DataFrame(GCN_VIT, columns=TEST_OBJECTS).mean()  # per object, averaged over seeds
    h3 = significance_row(page, "CLIPGraphs (gcn), ViT-H/14, text", "zero-shot CLIP, ViT-H/14, text")
    want = expected(ours, pd.Series(ZERO_VIT, index=TEST_OBJECTS))
    assert {k: h3[k] for k in want} == want
    gpt = significance_row(page, "CLIPGraphs on text features, unseen categories, ViT-H/14 (NOT comparable)", "GPT-3")
    want = expected(ours, pd.Series(GPT3))
    assert want["n pairs"] == "4" and {k: gpt[k] for k in want} == want
    assert "scipy.stats.wilcoxon" in page and "default_rng(0)" in page


def test_image_cells_keep_to_their_command(reports):
    table2 = (reports[0] / "images.md").read_text().split("## Table III")[0]
    assert cells(table2, "ConvNeXt")[1] == "0.600"  # not the newer run with evaluate.ties=pessimistic
    others = (reports[0] / "images.md").read_text().split("## Other configurations")[1].split("##")[0]
    assert "- Table II, ConvNeXt: 1 run with this cell's choices ran another configuration and is left out " \
        "(the newest: `evaluate.ties=pessimistic` (recipe: expected))." in others
    assert cells(table2, "RN50 (synthetic: random-init encoder)")[1] == "0.300"  # its own cell, marked
    assert not any(line.startswith("| RN50 |") or line.startswith("| RN50  ") for line in table2.splitlines())


def test_table1_names_what_it_left_out(reports):
    others = (reports[0] / "baselines.md").read_text().split("## Other configurations")[1].split("##")[0]
    assert "- RN50: 1 run with `encoder=rn50` ran another configuration and is left out " \
        "(the newest: `evaluate.ties=optimistic` (recipe: expected))." in others
    assert others.count("\n- ") == 1


def test_the_full_grid_names_what_it_left_out(reports):
    grid = (reports[0] / "ablations.md").read_text().split("## The full grid")[1].split("###")[0]
    assert "1 run with `+ablation=full` ran another configuration and is left out (the newest: " \
        "`train.epochs=10` (recipe: 300))." in grid


def test_missing_cells_are_listed(reports):
    images = (reports[0] / "images.md").read_text().split("## Missing cells")[1]
    assert "Table II, ViT: no image-feature runs" in images
    significance = (reports[0] / "significance.md").read_text().split("## Missing cells")[1]
    assert "H2, A = untuned CLIP image, ViT (Table II), B = CLIP text (Table I): ViT: A has no finished runs" in significance
    index = (reports[0] / "README.md").read_text()
    assert "[significance.md](significance.md)" in index and "[sweeps.md](sweeps.md)" in index


def test_regeneration_is_byte_identical(reports):
    first, second = reports
    names = sorted(p.name for p in first.iterdir())
    assert names == sorted(p.name for p in second.iterdir())
    assert {"README.md", "sweep_tk_history.png", "sweep_tk_contour.png", "unseen_bars.png"} <= set(names)
    for name in names:
        assert (first / name).read_bytes() == (second / name).read_bytes(), name


def test_provenance_keeps_the_dirty_mark_and_lists_each_commit_once() -> None:
    commit = "b5aa69ce5207c0ffee0123456789abcdef012345"
    runs = pd.DataFrame({"start_time": pd.to_datetime(["2026-12-13 12:34", "2026-12-13 12:44"], utc=True),
                         "tags.cg.commit": [commit, commit + "-dirty"], "tags.cg.command": ["python -m cg.run"] * 2})
    assert "at commit(s) `b5aa69ce5207`, `b5aa69ce5207-dirty`." in provenance(runs, {})
