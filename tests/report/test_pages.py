"""Every page from one tiny MLflow store whose metrics and per-object APs the test chose (``pages_store.py``)."""
import numpy as np
import pandas as pd

from cg.report.markdown import provenance
from tests.report.pages_store import AP, GCN_VIT, cells, column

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
