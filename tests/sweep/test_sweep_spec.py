"""A search-space file is checked before any trial runs; a bad one is one error naming file, field and value."""
from __future__ import annotations

from pathlib import Path

import optuna
import pytest
from optuna.distributions import FloatDistribution, IntDistribution

from cg.sweep.__main__ import main
from cg.sweep.best import best_overrides, write_best
from cg.sweep.compose import check_space
from cg.sweep.parent import study_params
from cg.sweep.spec import SweepSpecError, load_spec
from cg.sweep.study import _Progress
from tests.conftest import ROOT
from tests.sweep.conftest import TINY

SHIPPED = sorted((ROOT / "sweeps").glob("temperature_k*.yaml"))  # the CV sweeps: tests/sweep/test_sweep_cv.py


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "space.yaml"
    path.write_text(text)
    return path


def tiny_with(old: str, new: str) -> str:
    text = TINY.format(n_trials=4)
    assert old in text
    return text.replace(old, new)


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_the_shipped_sweeps_load_and_compose(path):
    spec = load_spec(path)
    assert spec.objective == "best_val_mAP" and spec.n_trials >= 30
    assert {p.key for p in spec.params} == {"loss.temperature", "sampling.k"}
    full = check_space(spec, list(spec.overrides))
    assert full.method.name == "clipgraphs" and full.features.source.embeddings == f"clip_{'ViT-H_14' if full.arch.name == 'vit' else 'RN50'}"


def test_a_categorical_parameter_and_a_step_load(tmp_path):
    text = tiny_with("  sampling.k: {type: int, low: 1, high: 16}",
                     "  sampling.k: {type: int, low: 2, high: 16, step: 2}\n  loss: {type: categorical, choices: [clipgraphs, infonce]}")
    spec = load_spec(write(tmp_path, text))
    assert [(p.key, p.type) for p in spec.params] == [("loss.temperature", "float"), ("sampling.k", "int"), ("loss", "categorical")]
    assert spec.name == "space" and spec.params[1].step == 2
    check_space(spec, list(spec.overrides))


@pytest.mark.parametrize("old, new, message", [
    ("n_trials: 4", "n_trails: 4", "n_trails: unknown key"),
    ("objective: best_val_mAP", "objective: test_mAP", "objective: expected a validation metric"),
    ("{type: int, low: 1, high: 16}", "{type: int, low: 16, high: 1}", "params.sampling.k: expected low < high"),
    ("{type: int, low: 1, high: 16}", "{type: integer, low: 1, high: 16}", "params.sampling.k.type: expected one of"),
    ("{type: int, low: 1, high: 16}", "{type: int, low: 1.5, high: 16}", "params.sampling.k.low: expected an integer"),
    ("{type: int, low: 1, high: 16}", "{type: int, low: 1, high: 16, choices: [1]}", "params.sampling.k.choices: unknown key"),
    ("low: 0.01, high: 50.0, log: true", "low: 0.0, high: 50.0, log: true", "a log distribution needs low > 0"),
    ("{name: random, seed: 0}", "{name: grid}", "sampler.name: expected one of"),
    ("{name: random, seed: 0}", "{name: random, seed: 0, bogus: 1}", "sampler.bogus: unknown key"),
    ("{name: random, seed: 0}", "random", "sampler: expected a mapping with a name"),
    ("overrides: [", "overrides: [5, ", "overrides: expected a list of key=value Hydra overrides"),
    ("  sampling.k:", "  +sampling.k:", "params: expected a Hydra override key such as loss.temperature"),
    ("  sampling.k:", "  hydra.verbose:", "params: expected a Hydra override key such as loss.temperature"),
    ("low: 0.01, high: 50.0, log: true", "low: 0.01, high: 50.0, log: 1", "params.loss.temperature.log: expected true"),
    ("{type: int, low: 1, high: 16}", "{type: categorical, choices: []}",
     r"params.sampling.k.choices: expected a non-empty list of scalars"),
    ("{type: int, low: 1, high: 16}", "{type: categorical, choices: [[1, 2]]}",
     r"params.sampling.k.choices: expected a non-empty list of scalars"),
    ("n_startup_trials: 1, n_warmup_steps: 0", "patience: 3", "pruner.patience: unknown key"),
    ("overrides: [", "overrides: [loss.temperature=0.2, ", "searched parameter cannot also be fixed"),
    ("overrides: [", "overrides: ['seed=0,1', ", "a fixed override sets one value"),
    ("interval: 1, grace_period: 6", "interval: 6, grace_period: 6", "heartbeat.grace_period: expected more"),
])
def test_a_bad_file_names_the_field_and_the_value(tmp_path, old, new, message):
    path = write(tmp_path, tiny_with(old, new))
    with pytest.raises(SweepSpecError, match=message) as error:
        load_spec(path)
    assert str(error.value).startswith(f"{path}: ")


@pytest.mark.parametrize("old, new, message", [
    ("  sampling.k:", "  sampling.kk:", "params.sampling.kk: no such config key"),
    ("{type: int, low: 1, high: 16}", "{type: float, low: 1.0, high: 16.0}", "params.sampling.k: .*sampling.k"),
    ("low: 0.01, high: 50.0, log: true", "low: -1.0, high: 50.0", "params.loss.temperature: loss.temperature=-1.0"),
    ("overrides: [", "overrides: [loss=no_such_loss, ", "overrides: .*no_such_loss"),
])
def test_a_file_that_conf_rejects_fails_before_any_trial(tmp_path, old, new, message):
    spec = load_spec(write(tmp_path, tiny_with(old, new)))
    with pytest.raises(SweepSpecError, match=message):
        check_space(spec, list(spec.overrides))


@pytest.mark.parametrize("name", ["o'clock", "../escape", "a b", ""])
def test_a_study_name_is_a_plain_word(tiny_spec, tmp_path, name):
    """It names a folder, a config file and an MLflow search: a quote or a slash would reach all three."""
    from cg.sweep.study import SweepOptions, run_study

    with pytest.raises(SweepSpecError, match="study name .*: expected letters, digits"):
        run_study(load_spec(tiny_spec), SweepOptions(study_name=name or " ", directory=tmp_path / "study"))
    assert not (tmp_path / "study").exists()


def test_the_heartbeat_defaults_to_5_s_and_a_20_s_grace(tmp_path):
    text = tiny_with("heartbeat: {interval: 1, grace_period: 6}  # a loaded machine delays beats by seconds\n", "")
    assert "heartbeat" not in text
    assert load_spec(write(tmp_path, text)).heartbeat == {"interval": 5, "grace_period": 20}
    for given, want in (("grace_period: 30", {"interval": 5, "grace_period": 30}),
                        ("interval: 2", {"interval": 2, "grace_period": 20})):  # a key left out takes its default
        assert load_spec(write(tmp_path, tiny_with("interval: 1, grace_period: 6", given))).heartbeat == want


def test_the_cli_reads_its_arguments_from_the_command_line(tiny_spec, monkeypatch, capsys):
    monkeypatch.setattr("sys.argv", ["cg.sweep", "--n-trials", "-1", str(tiny_spec)])
    assert main() == 2
    assert capsys.readouterr().err == "error: --n-trials -1: expected >= 0\n"


def test_a_progress_line_says_what_a_trial_tried_got_and_took(tiny_spec, monkeypatch):
    clock = iter([100.0, 112.5, 112.5])  # started, then the trial's end (read twice)
    monkeypatch.setattr("cg.sweep.study.time.monotonic", lambda: next(clock))
    lines = []
    progress = _Progress(load_spec(tiny_spec), 4, lines.append)
    study = optuna.create_study(direction="maximize")
    study.add_trial(optuna.trial.create_trial(params={"loss.temperature": 0.12345},
                                              distributions={"loss.temperature": FloatDistribution(0.01, 1.0)}, value=0.5))
    progress(study, study.trials[0])
    assert lines == ["[1/4] trial 0 best_val_mAP 0.5000 | loss.temperature=0.1235 | best 0.5000 (trial 0) | 12.5 s"]


def test_the_best_recipe_leaves_the_tracking_overrides_and_their_password_out(tiny_spec, tmp_path):
    """The exported file may be committed: where runs are logged (and a database's password) stays the rerunning
    command's business; the study's params keep the override, its password masked."""
    spec = load_spec(tiny_spec)
    base = ("train.epochs=6", "tracking.uri=postgresql://cg:s3cret@db/mlflow", "tracking=default", "seed=3")
    trial = optuna.trial.create_trial(params={"loss.temperature": 0.5, "sampling.k": 4}, value=0.5,
                                      distributions={"loss.temperature": FloatDistribution(0.01, 50.0),
                                                     "sampling.k": IntDistribution(1, 16)})
    assert best_overrides(spec, base, trial) == ["train.epochs=6", "seed=3", "loss.temperature=0.5", "sampling.k=4"]
    text = write_best(tmp_path, "tiny", spec, base, trial).read_text()
    assert "tracking" not in text and "epochs: 6" in text and "seed: 3" in text
    params = study_params(spec, "tiny", base)
    assert params["fixed.tracking.uri"] == "postgresql://cg:***@db/mlflow" and params["fixed.seed"] == "3"
