"""A report cell takes a run only when its whole config is the cell's recipe (seeds, paths and progress aside)."""
from __future__ import annotations

import pandas as pd
from mlflow.tracking import MlflowClient
from omegaconf import OmegaConf

from cg.report.recipes import departures, differences, interpolated, matching, near_misses, other_configurations, recipe
from cg.report.runs import load_runs
from cg.run import run
from tests.conftest import compose_config


def log(client: MlflowClient, experiment: str, params: dict[str, str]) -> str:
    found = client.create_run(experiment, tags={"cg.role": "job"})
    for key, value in params.items():
        client.log_param(found.info.run_id, key, value)
    client.log_metric(found.info.run_id, "test_mAP", 0.5)
    client.set_terminated(found.info.run_id, "FINISHED")
    return found.info.run_id


def test_what_a_run_logs_is_its_recipe(real_data, tracking_uri, tmp_path):
    run(compose_config(["method=baseline", "encoder=glove"], tmp_path, quick=False))
    run(compose_config(["train.epochs=40", "train.tsne=false", "seed=3"], tmp_path, quick=False))
    runs = load_runs(tracking_uri, "clipgraphs")
    baseline, trained = runs.iloc[0], runs.iloc[1]
    assert list(matching(runs, recipe(("method=baseline", "encoder=glove"))).run_id) == [baseline.run_id]
    assert matching(runs, recipe(("method=baseline", "encoder=vit"))).empty
    assert list(matching(runs, recipe(("train.epochs=40",))).run_id) == [trained.run_id]  # seed, t-SNE aside
    assert differences(trained, recipe(("arch=vit",))) == ["`train.epochs=40` (recipe: 300)"]


def test_a_near_miss_is_another_configuration(tracking_uri):
    client = MlflowClient(tracking_uri)
    experiment = client.create_experiment("clipgraphs")
    cell = recipe(("arch=vit", "model=gcn"))
    exact = log(client, experiment, {**cell.params, "seed": "1"})
    debug = log(client, experiment, {**cell.params, "train.epochs": "20", "debug": "fast"})
    extra = log(client, experiment, {**cell.params, "train.clip": "1.0"})  # a key the recipe does not have
    other_arch = log(client, experiment, {**cell.params, "arch": "rn50"})
    runs = load_runs(tracking_uri, "clipgraphs")
    assert list(matching(runs, cell).run_id) == [exact]
    assert set(near_misses(runs, cell, ("method", "arch", "model")).run_id) == {debug, extra}
    assert other_arch not in set(near_misses(runs, cell, ("method", "arch", "model")).run_id)
    free = matching(runs, cell, free=("arch",))
    assert set(free.run_id) == {exact, other_arch}  # a free group may take any value


def test_differences_name_keys_only_one_side_has():
    cell = recipe(("arch=vit",))
    run = pd.Series({f"params.{k}": v for k, v in cell.params.items()} | {"params.train.clip": "1.0"})
    assert differences(run, cell) == ["`train.clip=1.0` (recipe: None)"]
    missing = run.drop(["params.train.clip", "params.train.epochs"])
    assert differences(missing, cell) == ["`train.epochs=None` (recipe: 300)"]


def test_relative_interpolations_point_where_omegaconf_resolves_them():
    task = OmegaConf.create({"seed": 7, "a": {"y": 2, "b": {"x": 1, "c": {"x": 3, "same": "${.x}", "up": "${..x}",
                                                                         "top": "${...y}", "root": "${seed}"}}}})
    found = interpolated(task)
    assert found == {"a.b.c.same": "a.b.c.x", "a.b.c.up": "a.b.x", "a.b.c.top": "a.y", "a.b.c.root": "seed"}
    for key, source in found.items():  # each source holds the value OmegaConf resolves the key to
        assert OmegaConf.select(task, key) == OmegaConf.select(task, source)


def _logged(cell, **changes) -> dict:
    """A run's params column by column: ``cell``'s own, with ``changes`` (``None``: not logged)."""
    return {f"params.{k}": v for k, v in cell.params.items()} | {f"params.{k}": v for k, v in changes.items()}


def test_a_match_needs_every_param_of_the_recipe_and_no_other_the_free_ones_aside():
    cell = recipe(("arch=vit",))
    runs = pd.DataFrame([_logged(cell), _logged(cell, **{"train.epochs": None}), _logged(cell, **{"train.clip": "1.0"})])
    assert matching(runs, cell).index.tolist() == [0]  # one logged no epochs, one a key the recipe lacks
    assert matching(runs, cell, free=("train",)).index.tolist() == [0, 1, 2]
    assert matching(runs.drop(columns=["params.train.epochs"]), cell).empty  # a param no run logged
    assert near_misses(runs.drop(columns=["params.arch"]), cell, ("arch",)).empty  # nor a choice


def test_departures_are_what_a_run_logged_against_the_recipe():
    cell = recipe(("arch=vit",))
    run = pd.Series(_logged(cell, **{"train.epochs": "20", "train.lr": None, "train.clip": "1.0"}))
    assert departures(run, cell) == ["`train.epochs=20` (recipe: 300)"]  # not what it did not log, nor extra keys
    assert departures(run, cell, free=("train",)) == []


def test_other_configurations_say_how_many_and_the_newest_ones_first_departures():
    cell = recipe(("arch=vit",))
    assert other_configurations(pd.DataFrame(), cell) == ""
    one = pd.DataFrame([_logged(cell, **{"train.epochs": "20"})])
    assert other_configurations(one, cell) == ("1 run with the cell's choices ran another configuration and is left "
                                               "out (the newest: `train.epochs=20` (recipe: 300)).")
    keys = sorted(key for key in cell.params if key.startswith("train."))[:4]
    newest = _logged(cell, **{key: "changed" for key in keys})
    said = other_configurations(pd.DataFrame([one.iloc[0].to_dict(), newest]), cell, who="the paper's choices")
    named = ", ".join(f"`{key}=changed` (recipe: {cell.params[key]})" for key in keys[:3])
    assert said == (f"2 runs with the paper's choices ran another configuration and are left out (the newest: "
                    f"{named}).")
