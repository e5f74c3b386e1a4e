"""Every ``python -m cg.run`` and ``python -m cg.sweep`` command the README shows still composes on this checkout
and passes the checks a run makes before it starts, so a renamed option, key or group fails here and not in a
reader's shell: a command's first job is composed and validated, each other value it sweeps is checked on its
own (an option must exist, a value must pass the schema), and a sweep's file loads and its trials' base config
composes. The README's stand-ins for a user's image folder (``/data/irona``, ``DIR``) become an empty folder;
running the commands is ``tests/test_entry_points.py``'s part (and the presets' and shipped sweeps' own spaces
are ``tests/sweep``'s)."""
from __future__ import annotations

import copy
import functools
import re
import shlex
from pathlib import Path

import pytest
from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra._internal.utils import create_config_search_path
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf

from cg.config import CONF, compose
from cg.config.validation import check_schema, validate
from cg.errors import ConfigError, one_line
from cg.sweep.__main__ import parse_args
from cg.sweep.compose import task_config
from cg.sweep.spec import load_spec
from tests.conftest import ROOT

FOLDERS = ("/data/irona", "DIR")  # the README's stand-ins for a user's image folder
# what names a file of the user's, or a study only a sweep makes: such a command is run elsewhere, not composed here
ELSEWHERE = re.compile(r"<[^>]*>|STORE_PATH")


def readme_commands() -> list[str]:
    """The README's ``python -m cg.run|cg.sweep`` commands: each line of its bash blocks (continuations joined,
    comments and a closing quote of ``bash -c '...'`` dropped) and each one quoted inline in its prose."""
    text = (ROOT / "README.md").read_text()
    found = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for line in block.replace("\\\n", " ").splitlines():
            if match := re.search(r"python -m cg\.(?:run|sweep)\b[^'#]*", line):
                found.append(match.group(0))
    found += re.findall(r"`(python -m cg\.(?:run|sweep)\b[^`]*)`", text)
    return sorted({" ".join(command.split()) for command in found if not ELSEWHERE.search(command)})


def check_run(arguments: list[str]) -> int:
    """Compose and validate ``python -m cg.run ARGUMENTS``'s first job (a multirun's with an ablation preset's
    axes at their first values), then check each other value swept on its command line: an option of a group
    must exist, a value must pass the schema in the first job's place. Returns how many such values it checked."""
    multirun = bool({"-m", "--multirun"} & set(arguments))
    parser = OverridesParser.create()
    overrides = parser.parse_overrides([a for a in arguments if a not in ("-m", "--multirun")])
    first = [_at_first(o) for o in overrides]
    full = compose(first, with_hydra=True)
    preset = (full.hydra.sweeper.get("params") or {}) if multirun else {}  # +ablation=...'s axes
    if preset:
        axes = parser.parse_overrides([f"{key}={value}" for key, value in preset.items()])
        full = compose([*map(_at_first, axes), *first], with_hydra=True)
    task = task_config(full)
    validate(task)
    checked = 0
    for override in (o for o in overrides if o.is_sweep_override()):
        for value in list(override.sweep_string_iterator())[1:]:  # the first is in the composed job
            if override.key_or_group in full.hydra.runtime.choices:
                options = group_options(override.key_or_group)
                if value not in options:
                    raise LookupError(f"{override.key_or_group}={value}: expected one of {options}")
            else:
                check_schema(_with(task, override.key_or_group, value))
            checked += 1
    return checked


def _at_first(override: Override) -> str:
    """An override as ``key=value``, a sweep at its first value."""
    if not override.is_sweep_override():
        return override.input_line
    return f"{override.key_or_group}={next(override.sweep_string_iterator())}"


@functools.cache
def group_options(group: str) -> list[str]:
    """The options Hydra lists for config group ``group`` (``conf/``'s files and the plugins' stored ones)."""
    return ConfigLoaderImpl(config_search_path=create_config_search_path(str(CONF))).get_group_options(group)


def _with(task: DictConfig, key: str, value: str) -> DictConfig:
    """A copy of ``task`` with ``key`` set to ``value`` (the schema converts it, as it converts a command line's)."""
    changed = copy.deepcopy(task)
    OmegaConf.update(changed, key, value, force_add=True)
    return changed


def check_sweep(arguments: list[str]) -> None:
    """Parse ``python -m cg.sweep ARGUMENTS``, load its search-space file and check the config every trial starts
    from (the shipped files' spaces: tests/sweep/test_sweep_spec.py and test_sweep_cv.py)."""
    args = parse_args(arguments)
    spec = load_spec(ROOT / args.spec)
    validate(compose([*spec.overrides, *args.overrides]))


@pytest.fixture(scope="module")
def image_folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("irona")


def test_the_readme_shows_the_commands_this_test_checks():
    commands = readme_commands()
    assert "python -m cg.run -m +ablation=full hydra/launcher=parallel" in commands
    assert "python -m cg.sweep sweeps/temperature_k.yaml --export" in commands
    assert "python -m cg.run features=images images=DIR" in commands  # quoted in the prose
    assert not any("#" in c or c.endswith("'") for c in commands)
    assert len(commands) >= 25


def test_every_readme_command_composes_and_passes_the_checks_before_a_run(image_folder):
    failed = []
    for command in readme_commands():
        arguments = [re.sub("|".join(map(re.escape, FOLDERS)) + "$", str(image_folder), a)
                     for a in shlex.split(command)[3:]]
        try:
            check_sweep(arguments) if command.startswith("python -m cg.sweep") else check_run(arguments)
        except Exception as error:  # every stale command named at once
            failed.append(f"{command}: {one_line(error)}")
    assert not failed, "\n".join(failed)


def test_a_renamed_option_or_a_bad_value_in_a_command_is_caught():
    assert check_run(["-m", "loss=triplet,margin", "arch=vit,rn50,convnext", "seed=0"]) == 3
    with pytest.raises(LookupError, match="loss=no_such_loss: expected one of"):  # a swept value but the first
        check_run(["-m", "loss=triplet,no_such_loss", "arch=vit"])
    with pytest.raises(ConfigError, match="seed"):  # a swept value of a key, in the first job's place
        check_run(["-m", "seed=0,-1"])
    with pytest.raises(HydraException, match="no_such_model"):
        check_run(["model=no_such_model"])
    with pytest.raises(ConfigError, match="sampling.k"):  # beside a preset's axes
        check_run(["-m", "+ablation=sampling", "sampling.k=-1"])
    with pytest.raises(ConfigError, match="train.lr"):
        check_sweep(["sweeps/temperature_k.yaml", "--n-trials", "2", "train.lr=-1"])
