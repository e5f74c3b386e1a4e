"""A command line argparse refuses ends as all bad input does: one line on stderr naming what is wrong, exit 2."""
from __future__ import annotations

import importlib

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
    main = importlib.import_module(module if module in ("cg.rerun", "cg.predict") else f"{module}.__main__").main
    with pytest.raises(SystemExit) as stopped:
        main(argv)
    assert stopped.value.code == 2
    prog = f"python -m {module}" + (" synth" if module == "cg.features" else "")
    assert capsys.readouterr().err == f"error: {message} (see {prog} --help)\n"


def test_from_a_fresh_interpreter(tmp_path):
    one_line_error(User(tmp_path).run("python -m cg.report --output x", expect=None),
                   "error: unrecognized arguments: --output x (see python -m cg.report --help)")


def test_what_builds_no_graph_never_imports_pyg(tmp_path):
    """PyG imports torch._dynamo (~2 s of every process that imports it): the commands' modules, a checked
    zero-shot config and the adapters' setup leave it to the commands that build a graph."""
    code = ("import sys, cg.run, cg.report.__main__, cg.predict, cg.rerun, cg.train.adapt; from cg.config import "
            "compose; from cg.config.validation import validate; validate(compose(['method=zero_shot'])); validate(compose(['method=prototypes'])); "
            "print(sorted(m for m in sys.modules if m.startswith(('torch_geometric', 'torch._dynamo'))))")
    assert User(tmp_path).run(f'python -c "{code}"').stdout.strip() == "[]"
    graph = "import sys, cg.graph.build as b, torch; b.isolated(torch.ones(2, 3)); print('torch_geometric' in sys.modules)"
    assert User(tmp_path).run(f'python -c "{graph}"').stdout.strip() == "True"  # the check sees an import


def test_the_report_never_imports_torch(tmp_path):
    """It reads MLflow and composes configs only: torch would be ~2 s of every ``cg.report`` for nothing. The
    tracking and sweep packages import nothing themselves, so the report's few names from them stay light."""
    code = ("import sys, cg.report.__main__; from cg.config import compose; compose(['arch=rn50']); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'torch_geometric', 'open_clip')))")
    assert User(tmp_path).run(f'python -c "{code}"').stdout.strip() == "[]"
    assert User(tmp_path).run('python -c "import sys, cg.tracking.mlflow_run; print(\'torch\' in sys.modules)"'
                              ).stdout.strip() == "True"  # the check sees an import
