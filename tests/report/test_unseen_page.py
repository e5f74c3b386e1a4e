"""The unseen page from a tiny MLflow store whose per-object APs the test chose: both protocols, both
selections, the paired gains (recomputed with scipy) and the goals, read on the recommended recipe."""
import functools
import shutil

import numpy as np
import pytest
from mlflow.tracking import MlflowClient
from scipy.stats import wilcoxon

from cg.config import CONF, compose
from cg.report import recipes, unseen
from cg.report.__main__ import main
from cg.report.confusions import summed
from cg.report.defaults import paper_defaults
from cg.report.runs import load_runs, split_sweeps
from cg.report.unseen_cells import RECOMMENDED as RECOMMENDED_SYSTEM
from cg.report.unseen_cells import SYSTEMS, ZERO_SHOT, housekeep_runs, interval
from tests.conftest import new_store
from tests.report.pages_store import cells, log_confusion, log_run

TEST = ["fork", "glass", "hammer", "iron", "cup", "bowl"]  # Housekeep's test objects in this store
ALL = ["apple", "bowl", "cup", "drill", "fork", "glass", "hammer", "iron", "knife", "lamp"]
FOLD_OF = {o: i % 5 for i, o in enumerate(ALL)}  # the nested cross-validation's outer folds
BASE = {"arch": "vit", "features": "released_text", "protocol": "unseen", "labels": "released",
        "protocol.split.folds": "None", "protocol.split.seed": "0"}
ZERO = [0.5, 0.2, 0.25, 0.5, 1.0, 0.1]
WISE_CV = [[1.0, 0.5, 0.5, 1.0, 1.0, 0.5], [1.0, 0.5, 0.25, 1.0, 1.0, 0.33]]  # two seeds
RECOMMENDED = [[1.0, 1.0, 0.5, 1.0, 1.0, 0.5]] * 2
NESTED_ZERO = dict(zip(ALL, [0.5, 0.2, 0.3, 0.25, 0.5, 0.1, 0.2, 0.5, 1.0, 0.25]))
NESTED_OURS = dict(zip(ALL, [1.0, 0.5, 0.5, 0.25, 1.0, 0.5, 0.5, 1.0, 1.0, 0.5]))


ROOMS = ["kitchen", "bathroom", "bedroom"]
CONFUSION = {  # (R, R) top-1 counts logged by the zero-shot run and the two seeds of the recommended one
    "zero": [[1, 1, 0], [0, 2, 0], [1, 0, 1]], 0: [[2, 0, 0], [0, 2, 0], [0, 1, 1]], 1: [[1, 1, 0], [0, 2, 0], [0, 0, 2]],
}


def split_rooms(train, val, test):
    """The ``cg.split.rooms.*`` tags of a split whose parts have these objects per room (ROOMS' order)."""
    return {f"cg.split.rooms.{part}": ",".join(f"{r}:{n}" for r, n in zip(ROOMS, counts))
            for part, counts in (("train", train), ("val", val), ("test", test))}


HOUSEKEEP_ROOMS = split_rooms([3, 1, 0], [1, 0, 0], [1, 2, 3])  # selection objects .8/.2/0, test 1/6, 2/6, 3/6


def fill(client, exp):
    zero = log_run(client, exp, {**BASE, "method": "zero_shot", "seed": "0"}, {}, (TEST, ZERO),
                   tags={"cg.annotation_gt.agree": "120", "cg.annotation_gt.n": "269", **HOUSEKEEP_ROOMS})
    log_confusion(client, zero, CONFUSION["zero"], ROOMS)
    for seed, ap in enumerate(WISE_CV):
        log_run(client, exp, {**BASE, "method": "wise", "selection": "cv", "seed": str(seed)},
                {"best_val_mAP": 0.7 + seed / 10}, (TEST, ap))
        # plain prototypes with cv are not the recommended experiment: their own row, never the recommended one
        log_run(client, exp, {**BASE, "method": "prototypes", "selection": "cv", "seed": str(seed)}, {}, (TEST, [0.0] * 6))
        ours = log_run(client, exp, {**BASE, "method": "prototypes", "selection": "cv_category", "labels": "mixed", "seed": str(seed),
                                     "experiment": "ours_unseen"}, {"best_val_mAP": 0.8}, (TEST, RECOMMENDED[seed]))
        log_confusion(client, ours, CONFUSION[seed], ROOMS)
    # the newest recommended run is a short debugging run: another configuration, in no number
    debug = log_run(client, exp, {**BASE, "method": "prototypes", "selection": "cv_category", "labels": "mixed", "seed": "0",
                                  "experiment": "ours_unseen", "method.adapter.steps": "20"}, {"best_val_mAP": 0.99},
                    (TEST, [0.01] * 6))
    log_confusion(client, debug, [[0, 0, 9], [9, 0, 0], [0, 9, 0]], ROOMS)
    # a run of the experiment as it was before (random folds, released labels): not the recipe's row
    log_run(client, exp, {**BASE, "method": "prototypes", "selection": "cv", "seed": "2", "experiment": "ours_unseen"},
            {"best_val_mAP": 0.95}, (TEST, [0.02] * 6))
    # a val-selection run, and a run of another label source: neither may enter the cv cell
    log_run(client, exp, {**BASE, "method": "prototypes", "selection": "val", "seed": "0"}, {"best_val_mAP": 0.9},
            (TEST, [0.5] * 6))
    log_run(client, exp, {**BASE, "method": "prototypes", "selection": "cv", "labels": "housekeep_top", "seed": "0"},
            {}, (TEST, [0.1] * 6))
    # the published recipe, and a grid run with another loss: the ablations' run, not an other configuration here
    published = {**{k: str(v) for k, v in paper_defaults().items()}, **BASE, "selection": "val", "seed": "0"}
    log_run(client, exp, published, {"best_val_mAP": 0.4}, (TEST, [0.25] * 6))
    log_run(client, exp, {**published, "loss": "triplet"}, {"best_val_mAP": 0.5}, (TEST, [0.05] * 6))
    for fold in range(5):
        objects = [o for o in ALL if FOLD_OF[o] == fold]
        nested = {**BASE, "protocol.split.folds": "5", "protocol.split.fold": str(fold), "seed": "0"}
        log_run(client, exp, {**nested, "method": "zero_shot"}, {}, (objects, [NESTED_ZERO[o] for o in objects]),
                tags=split_rooms([2, 2, 2], [0, 0, 0], [1, 1, fold % 4]))  # folds 0 and 4: the same rooms
        log_run(client, exp, {**nested, "method": "prototypes", "selection": "cv_category", "labels": "mixed", "experiment": "ours_unseen"},
                {},
                (objects, [NESTED_OURS[o] for o in objects]))


@pytest.fixture(scope="module")
def store(empty_store, tmp_path_factory):
    root = tmp_path_factory.mktemp("unseen")
    uri = new_store(empty_store, root / "mlflow.db")
    client = MlflowClient(uri)
    fill(client, client.create_experiment("clipgraphs", artifact_location=(root / "artifacts").as_uri()))
    for out in ("out", "again"):
        main(["--out", str(root / out), "--tracking-uri", uri])
    return root, uri


@pytest.fixture(scope="module")
def page(store):
    return (store[0] / "out" / "unseen.md").read_text()


def section(page, title):
    return page.split(f"## {title}\n")[1].split("\n## ")[0]


REC = "anchored prototypes, mixed labels, recommended (`+experiment=ours_unseen`)"


def cell(page, title, row, column="ViT-H/14"):
    """The cell of the row whose method (and, given as "method / selection", selection) match."""
    part = section(page, title)
    header = cells(part, "method")
    method, _, selection = row.partition(" / ")
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in part.splitlines() if line.startswith("| ")]
    (found,) = [r for r in rows if r[0] == method and (not selection or r[1] == selection)]
    return found[header.index(column)]


def gain(a, b):
    diff = np.asarray(a) - np.asarray(b)
    return f"{diff.mean():+.3f} (p={wilcoxon(diff, alternative='two-sided').pvalue:.2g})"


def test_housekeep_cells_are_the_seed_means_of_their_own_configuration(page):
    means = [np.mean(ap) for ap in WISE_CV]
    assert cell(page, "Housekeep's split: test mAP", "zero-shot CLIP") == f"{np.mean(ZERO):.3f}"  # one run: its value
    assert cell(page, "Housekeep's split: test mAP", "WiSE-FT / cv") == \
        f"{np.mean(means):.3f} ± {np.std(means, ddof=1):.3f} (n=2)"
    assert cell(page, "Housekeep's split: selection score", "WiSE-FT / cv") == "0.750 ± 0.071 (n=2)"
    assert cell(page, "Housekeep's split: test mAP", "anchored prototypes / val") == "0.500"
    assert cell(page, "Housekeep's split: test mAP", "CLIPGraphs as published (gcn)") == "0.250"  # not the triplet run
    # the Housekeep-label runs have their own row; the nested folds never enter a Housekeep cell
    assert cell(page, "Housekeep's split: test mAP", "anchored prototypes, Housekeep labels (one room)") == \
        "0.100"
    assert cell(page, "Housekeep's split: test mAP", REC) == f"{np.mean(RECOMMENDED[0]):.3f} ± 0.000 (n=2)"


def test_gains_are_paired_over_objects_against_scipy(page):
    per_object = np.mean(WISE_CV, axis=0)
    order = np.argsort(TEST)  # pairs in object-name order: the same differences either way
    assert cell(page, "Housekeep's split: test mAP gain over zero-shot", "WiSE-FT / cv") == \
        gain(per_object[order], np.array(ZERO)[order])


def test_nested_cv_pools_the_outer_folds(page):
    fold_means = [np.mean([NESTED_OURS[o] for o in ALL if FOLD_OF[o] == f]) for f in range(5)]
    assert cell(page, "Nested cross-validation: test mAP over 5 outer folds", REC) \
        == f"{np.mean(fold_means):.3f} ± {np.std(fold_means, ddof=1):.3f} (n=5)"
    names = sorted(ALL)
    assert cell(page, "Nested cross-validation: test mAP gain over zero-shot", REC) \
        == gain([NESTED_OURS[o] for o in names], [NESTED_ZERO[o] for o in names])


def test_goals_are_read_on_the_recommended_recipe(page):
    goals = section(page, "Goals (recommended recipe)")
    rec, zero = np.mean(RECOMMENDED[0]), np.mean(ZERO)
    assert f"ViT-H/14, Housekeep's split: test mAP gain over zero-shot {rec - zero:.3f} against 0.10: met" in goals
    assert f"ViT-H/14, Housekeep's split: test mAP {rec:.3f} against 0.58: met" in goals
    nested = np.mean([np.mean([NESTED_OURS[o] for o in ALL if FOLD_OF[o] == f]) for f in range(5)]) - \
        np.mean([np.mean([NESTED_ZERO[o] for o in ALL if FOLD_OF[o] == f]) for f in range(5)])
    assert f"ViT-H/14, nested cross-validation: mean test mAP gain over zero-shot {nested:.3f} against 0.08" in goals
    assert "RN50, Housekeep's split: test mAP gain over zero-shot: not run yet" in goals


def test_a_missed_goal_says_by_how_much(empty_store, tmp_path):
    client = MlflowClient(new_store(empty_store, tmp_path / "mlflow.db"))
    exp = client.create_experiment("clipgraphs", artifact_location=(tmp_path / "artifacts").as_uri())
    log_run(client, exp, {**BASE, "method": "zero_shot", "seed": "0"}, {}, (TEST, [0.5] * 6))
    log_run(client, exp, {**BASE, "method": "prototypes", "selection": "cv_category", "labels": "mixed", "seed": "0",
                          "experiment": "ours_unseen"}, {}, (TEST, [0.55] * 6))
    main(["--out", str(tmp_path / "out"), "--tracking-uri", f"sqlite:///{tmp_path / 'mlflow.db'}"])
    goals = section((tmp_path / "out" / "unseen.md").read_text(), "Goals (recommended recipe)")
    assert "ViT-H/14, Housekeep's split: test mAP gain over zero-shot 0.050 against 0.10: missed by 0.050." in goals
    assert "ViT-H/14, Housekeep's split: test mAP 0.550 against 0.58: missed by 0.030." in goals


def test_missing_cells_name_their_commands(page):
    missing = page.split("## Missing cells")[1]
    assert "`python -m cg.run method=cache selection=cv arch=rn50`" in missing
    assert "`python -m cg.run +experiment=ours_unseen arch=rn50 protocol.split.folds=5 protocol.split.fold=F`" in missing


def test_the_verdict_puts_both_protocols_side_by_side(page):
    verdict = section(page, "Verdict across the two protocols")
    house = np.mean(RECOMMENDED[0]) - np.mean(ZERO)
    nested = np.mean([NESTED_OURS[o] - NESTED_ZERO[o] for o in ALL])
    # 6 Housekeep test objects (one tie) cannot reach p < 0.05; the 10 nested objects do
    assert (f"- {REC} (cv_category): gain over zero-shot on vit/rn50/convnext: Housekeep's split {house:+.3f}, "
            f"nested CV {nested:+.3f}; significant in both on 0 of 1 backbones.") in verdict


def test_the_annotations_agreement_with_the_truth_is_reported(page):
    part = section(page, "Annotations vs the released ground truth")
    assert "equals the released ground truth (`all_obj_rel.npy`, which every metric here uses) for 120 of 269 " \
        "objects (44.6%)." in part


def test_the_near_miss_is_an_other_configuration(page):
    others = section(page, "Other configurations")
    # the debugging run and the run of the experiment's former recipe: counted, the newest named
    assert (f"- {REC.replace('`', '')} (cv_category) / ViT-H/14, Housekeep's split: 2 runs with the cell's choices ran "
            "another configuration and are left out (the newest: `labels=released` (recipe: mixed), `selection=cv` "
            "(recipe: cv_category)).") in others
    assert len([line for line in others.splitlines() if line.startswith("- ")]) == 1  # the recipe runs are not


def bootstrap_interval(values, resamples=10_000, seed=0):
    """The 95 % percentile bootstrap interval of the mean, one resample at a time."""
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, len(values), size=(resamples, len(values)))
    return np.percentile([np.mean(values[row]) for row in draws], [2.5, 97.5])


def test_bar_heights_and_intervals_average_the_seeds_per_object(store):
    runs, _ = split_sweeps(load_runs(store[1], "clipgraphs"))
    wise = next(s for s in SYSTEMS if s.params == {"method": "wise"} and s.selection == "cv")
    mean, low, high = interval(housekeep_runs(runs, paper_defaults(), wise, "vit"), {})
    order = np.argsort(TEST)  # objects by name, as the report orders them before resampling
    per_object = np.mean(WISE_CV, axis=0)[order]
    assert mean == pytest.approx(per_object.mean(), abs=1e-12)
    assert (low, high) == pytest.approx(tuple(bootstrap_interval(per_object)), abs=1e-12)
    assert low < mean < high
    single = interval(housekeep_runs(runs, paper_defaults(), ZERO_SHOT, "vit"), {})  # one seed still has an interval
    assert single[1:] == pytest.approx(tuple(bootstrap_interval(np.array(ZERO)[order])), abs=1e-12)


def test_the_figure_is_embedded_and_regenerates_byte_identical(store, page):
    root, _ = store
    assert "![test mAP by backbone and method, with 95% intervals](unseen_bars.png)" in section(page, "Figure")
    assert "percentile bootstrap" in section(page, "Figure") and "default_rng(0)" in section(page, "Figure")
    png = (root / "out" / "unseen_bars.png").read_bytes()
    assert png.startswith(b"\x89PNG") and png == (root / "again" / "unseen_bars.png").read_bytes()


def test_the_confusion_figure_sums_the_cells_own_seeds(store, page):
    import mlflow

    mlflow.set_tracking_uri(store[1])
    runs = split_sweeps(load_runs(store[1], "clipgraphs"))[0]
    recommended = housekeep_runs(runs, paper_defaults(), RECOMMENDED_SYSTEM, "vit")
    total, n = summed(recommended)
    assert n == 2  # the debugging run's matrix is not among them
    expected = np.array(CONFUSION[0]) + np.array(CONFUSION[1])
    assert total.loc[ROOMS, ROOMS].to_numpy().tolist() == expected.tolist()
    part = section(page, "Which rooms are confused (ViT-H/14, Housekeep's split)")
    assert "![top-1 room against the true room](unseen_confusion_vit.png)" in part
    assert "zero-shot CLIP (n=1)" in part and "recommended (+experiment=ours_unseen) (cv_category) (n=2)" in part
    image = store[0] / "out" / "unseen_confusion_vit.png"
    assert image.read_bytes().startswith(b"\x89PNG")
    assert image.read_bytes() == (store[0] / "again" / "unseen_confusion_vit.png").read_bytes()


def test_the_splits_rooms_compare_the_selection_objects_with_the_test_objects(page):
    part = section(page, "The split's rooms")
    rows = [line.split("|")[1:-1] for line in part.splitlines() if line.startswith("| ")][1:]
    assert [[c.strip() for c in row] for row in rows] == \
        [["kitchen", "3", "1", "1"], ["bathroom", "1", "0", "2"], ["bedroom", "0", "0", "3"], ["all", "4", "1", "6"]]
    # train and val together (.8/.2/0) against the test objects (1/6, 2/6, 3/6): 0.5 (19/30 + 4/30 + 15/30);
    # the nested folds' distances 1/3, 0, 1/6, 4/15, 1/3 (one per fold: folds 0 and 4 are two splits)
    assert ("the test objects: 0.63 on Housekeep's split, 0.22 on average over the nested cross-validation's 5 "
            "splits (0.00 to 0.33)") in part
    assert ("The two rooms with the most train and val objects (kitchen, bathroom) hold 100% of them and 50% of the "
            "test objects; the two with the most test objects (bedroom, bathroom) hold 83% of them and 20% of the "
            "train and val objects") in part


def test_the_intro_states_the_recommended_recipes_label_weight(page, tmp_path):

    weight = compose(["+experiment=ours_unseen"]).labels.housekeep_weight
    assert f"(`mixed`: {1 - weight:g} the released room + {weight:g} the soft scores," in page
    other = tmp_path / "conf"  # the same recipe with another weight: the page follows the config, not its prose
    shutil.copytree(CONF, other)
    (other / "labels" / "mixed.yaml").write_text((CONF / "labels" / "mixed.yaml").read_text().replace(
        f"housekeep_weight: {weight}", "housekeep_weight: 0.4"))
    recipes.recipe.cache_clear()
    try:
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(recipes, "compose", functools.partial(compose, conf=other))
            assert "(`mixed`: 0.6 the released room + 0.4 the soft scores," in unseen.intro()
    finally:
        recipes.recipe.cache_clear()
