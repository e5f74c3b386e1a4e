"""A command line argparse refuses ends as all bad input does: one line on stderr naming what is wrong, exit 2."""
from __future__ import annotations

import importlib
import json

import pytest

from tests.cli import User, one_line_error

COMMANDS = {  # each command's parser, a mistyped option, and what argparse says of it
    "cg.data": (["verify", "--everything"], "unrecognized arguments: --everything"),
    "cg.features": (["synth", "--out", "x", "--objects", "many"], "argument --objects: invalid int value: 'many'"),
    "cg.predict": (["--text", "whisk"], "one of the arguments --run --checkpoint is required"),
    "cg.report": (["--output", "x"], "unrecognized arguments: --output x"),
    "cg.rerun": (["--all", "--threads", "two"], "argument --threads: invalid int value: 'two'"),
    "cg.sweep": (["s.yaml", "--n-trials", "ten"], "argument --n-trials: invalid int value: 'ten'"),
}


@pytest.mark.parametrize("module", sorted(COMMANDS))
def test_a_bad_command_line_is_one_line_and_exit_2(module, capsys):
    argv, message = COMMANDS[module]
    main = importlib.import_module(f"{module}.__main__").main
    with pytest.raises(SystemExit) as stopped:
        main(argv)
    assert stopped.value.code == 2
    prog = f"python -m {module}" + (" synth" if module == "cg.features" else "")
    assert capsys.readouterr().err == f"error: {message} (see {prog} --help)\n"


def test_from_a_fresh_interpreter(tmp_path):
    one_line_error(User(tmp_path).run("python -m cg.report --output x", expect=None),
                   "error: unrecognized arguments: --output x (see python -m cg.report --help)")


def loaded(tmp_path, code: str, prefixes: tuple[str, ...], expect: int = 0) -> list[str]:
    """The modules starting with one of ``prefixes`` that a fresh interpreter holds when it exits (with code
    ``expect``) after running ``code``."""
    held = f"sorted(m for m in sys.modules if m.startswith({prefixes!r}))"
    line = f"import atexit, json, sys; atexit.register(lambda: print(json.dumps({held}))); {code}"
    return json.loads(User(tmp_path).run(f'python -c "{line}"', expect).stdout.splitlines()[-1])  # after code's own


def test_what_builds_no_graph_never_imports_pyg(tmp_path):
    """PyG imports torch._dynamo (~2 s of every process that imports it): the commands' modules, a checked
    zero-shot config and the adapters' setup leave it to the commands that build a graph."""
    code = ("import cg.run, cg.report.reports, cg.predict.predictor, cg.rerun.reruns, cg.train.adapt; from cg.config import compose; "
            "from cg.config.validation import validate; validate(compose(['method=zero_shot'])); "
            "validate(compose(['method=prototypes']))")
    assert loaded(tmp_path, code, ("torch_geometric", "torch._dynamo")) == []
    graph = "import cg.graph.build as b, torch; b.isolated(torch.ones(2, 3))"
    assert "torch_geometric" in loaded(tmp_path, graph, ("torch_geometric",))  # the check sees an import


def test_the_report_never_imports_torch(tmp_path):
    """It reads MLflow and composes configs only: torch would be ~2 s of every ``cg.report`` for nothing. The
    tracking and sweep packages import nothing themselves, so the report's few names from them stay light."""
    code = "import cg.report.reports; from cg.config import compose; compose(['arch=rn50'])"
    assert loaded(tmp_path, code, ("torch", "open_clip")) == []  # torch_geometric too: "torch" prefixes it
    assert "torch" in loaded(tmp_path, "import cg.tracking.mlflow_run", ("torch",))  # the check sees an import


def test_fetching_the_data_and_reading_the_feature_command_line_never_import_torch(tmp_path):
    """``python -m cg.data fetch`` and ``verify`` and ``cg.features``' parser answer in a fraction of a second:
    the names of ``cg.data`` and ``cg.features`` whose modules need torch (~2 s) are imported when first read."""
    code = ("from cg.data.__main__ import main; import cg.features.__main__; "
            "main(['fetch', '--quiet']); main(['verify']); from cg.data import fetch, DataError; fetch()")
    assert loaded(tmp_path, code, ("torch",)) == []
    for name in ("cg.data; cg.data.objects", "cg.features; cg.features.read_store"):
        assert "torch" in loaded(tmp_path, f"import {name}", ("torch",))  # the check sees an import


@pytest.mark.parametrize("package", ["cg.data", "cg.features"])
def test_a_name_a_package_does_not_export_is_an_attribute_error(package):
    module = importlib.import_module(package)
    assert not hasattr(module, "nothing_of_that_name") and set(module.__all__) <= set(dir(module))
    assert all(getattr(module, name) is not None for name in module.__all__)


HEAVY = ("torch", "pandas", "mlflow", "optuna")


@pytest.mark.parametrize("module", ["cg.run", "cg.sweep.__main__", "cg.rerun.__main__", "cg.report.__main__",
                                    "cg.predict.__main__"])
def test_a_command_line_is_read_before_torch_and_mlflow_are_imported(module, tmp_path):
    """``--help`` and a bad argument or override answer in a second or two: the modules that run, sweep or
    rerun a job or read a store for the reports (torch, pandas, MLflow, Optuna: ~3-4 s) are imported once the
    command line is read."""
    assert loaded(tmp_path, f"import {module}", HEAVY) == []


def test_the_import_check_sees_an_import(tmp_path):
    """What makes the checks above able to fail: a module that imports the heavy ones is seen holding them."""
    assert {"mlflow", "optuna", "pandas"} <= set(loaded(tmp_path, "import cg.sweep.study", HEAVY))


@pytest.mark.parametrize("argv", [
    ["sampling.k=-1"], ["train.precision=fp16"], ["edges.spec.same_room.mode=x"],
    ["-m", "sampling.k=3,-1"],  # every job's schema is checked before k=3's classes are built
], ids=["run", "precision", "edge option", "multirun"])
def test_a_value_the_schema_refuses_is_refused_before_torch_and_mlflow_are_imported(argv, tmp_path):
    """Hydra builds the multirun callback in every ``cg.run`` before the job's config is checked: MLflow
    waits until a store is opened, and torch until the schema has accepted the values (the option names it
    checks against live in torch-free modules), so a bad value answers in under a second instead of 3-4."""
    code = f"import runpy; sys.argv = {['cg.run', *argv]!r}; runpy.run_module('cg.run', run_name='__main__')"
    assert loaded(tmp_path, code, ("torch", "mlflow"), expect=2) == []


def test_a_value_only_a_built_class_refuses_is_refused_before_mlflow_is_imported(tmp_path):
    """The network is built (on the meta device) to check its widths against the features': torch, not MLflow."""
    code = "import runpy; sys.argv = ['cg.run', 'model.net.in_dim=7']; runpy.run_module('cg.run', run_name='__main__')"
    held = loaded(tmp_path, code, ("torch", "mlflow"), expect=2)
    assert "torch" in held and not [m for m in held if m.startswith("mlflow")]
    assert "mlflow" in loaded(tmp_path, "import cg.tracking.mlflow_run; sys.exit(2)", ("mlflow",), expect=2)  # seen
