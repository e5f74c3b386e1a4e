"""The search-space file of a sweep: what is searched, what is optimised, how, and what is held fixed.

```yaml
name: temperature_k            # the study's name (default: the file's stem)
objective: best_val_mAP        # a validation metric the run logs; test metrics are never selected on
direction: maximize            # maximize | minimize
n_trials: 30                   # finished + pruned trials the study stops at (--n-trials overrides)
sampler: {name: tpe, seed: 0, n_startup_trials: 10}        # tpe | random
pruner: {name: median, n_startup_trials: 5, n_warmup_steps: 20, interval_steps: 1}  # median | none
heartbeat: {interval: 5, grace_period: 20}                 # seconds; a silent RUNNING trial is retried
params:                        # Hydra override keys (a config group's name picks an option)
  loss.temperature: {type: float, low: 0.01, high: 1.0, log: true}
  sampling.k: {type: int, low: 2, high: 64}
  loss: {type: categorical, choices: [clipgraphs, infonce]}
overrides: [arch=vit, train.epochs=100]                    # fixed for every trial
```
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import OverrideParseException

from cg.errors import UserError

OBJECTIVE_PREFIX = "best_val_"  # what the pipeline logs once per run about its validation split
PRUNE_METRIC = "val_mAP"  # logged at every evaluation, with the epoch as the step: the pruner's input


class SweepSpecError(UserError, ValueError):
    """A search-space file that cannot be used; the message names the file, the field and the value."""


@dataclass(frozen=True)
class ParamSpec:
    """One searched Hydra override key and its distribution."""

    key: str
    type: str  # float | int | categorical
    low: float | int | None = None
    high: float | int | None = None
    log: bool = False
    step: float | int | None = None
    choices: tuple = ()

    def extremes(self) -> list:
        """The values worth composing up front: the bounds, or every choice."""
        return list(self.choices) if self.type == "categorical" else [self.low, self.high]

    def describe(self) -> str:
        """The distribution in a few characters: ``float[0.01,1] log``, ``int[2,64] step 2``, ``categorical[a,b]``."""
        if self.type == "categorical":
            return f"categorical[{','.join(map(str, self.choices))}]"
        text = f"{self.type}[{_plain(self.low)},{_plain(self.high)}]"
        return text + (" log" if self.log else "") + (f" step {_plain(self.step)}" if self.step is not None else "")


def _plain(number: float | int) -> str:
    """``1.0`` as ``1``, ``0.01`` as ``0.01``: exact, without a float's trailing ``.0``."""
    return repr(number).removesuffix(".0")


@dataclass(frozen=True)
class SweepSpec:
    path: Path
    name: str
    params: tuple[ParamSpec, ...]
    objective: str = "best_val_mAP"
    direction: str = "maximize"
    n_trials: int = 30
    sampler: dict[str, Any] = field(default_factory=lambda: {"name": "tpe", "seed": 0})
    pruner: dict[str, Any] = field(default_factory=lambda: {"name": "median"})
    heartbeat: dict[str, int] = field(default_factory=lambda: {"interval": 5, "grace_period": 20})
    overrides: tuple[str, ...] = ()


TOP_KEYS = {"name", "objective", "direction", "n_trials", "sampler", "pruner", "heartbeat", "params", "overrides"}
PARAM_KEYS = {"float": {"type", "low", "high", "log", "step"}, "int": {"type", "low", "high", "log", "step"},
              "categorical": {"type", "choices"}}
SAMPLER_KEYS = {"tpe": {"name", "seed", "n_startup_trials"}, "random": {"name", "seed"}}
PRUNER_KEYS = {"median": {"name", "n_startup_trials", "n_warmup_steps", "interval_steps"}, "none": {"name"}}
HEARTBEAT_KEYS = {"interval", "grace_period"}


def load_spec(path: Path) -> SweepSpec:
    """Read and check a search-space file; raises ``SweepSpecError`` at the first problem."""
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise SweepSpecError(f"{path}: cannot read the search space: {error}") from error
    fail = _failer(path)
    if not isinstance(raw, dict):
        fail("", "expected a mapping at the top", raw)
    _known(fail, "", raw, TOP_KEYS)
    params = raw.get("params")
    if not isinstance(params, dict) or not params:
        fail("params", "expected a non-empty mapping of override keys to distributions", params)
    spec = SweepSpec(
        path=path,
        name=_name(fail, raw.get("name", path.stem)),
        params=tuple(_param(fail, key, value) for key, value in params.items()),
        objective=_objective(fail, raw.get("objective", "best_val_mAP")),
        direction=_one_of(fail, "direction", raw.get("direction", "maximize"), ("maximize", "minimize")),
        n_trials=_count(fail, "n_trials", raw.get("n_trials", 30), minimum=0),
        sampler=_options(fail, "sampler", raw.get("sampler", {"name": "tpe", "seed": 0}), SAMPLER_KEYS),
        pruner=_options(fail, "pruner", raw.get("pruner", {"name": "median"}), PRUNER_KEYS),
        heartbeat=_heartbeat(fail, raw.get("heartbeat", {"interval": 5, "grace_period": 20})),
        overrides=_overrides(fail, raw.get("overrides", [])),
    )
    fixed_keys = {o.key_or_group for o in OverridesParser.create().parse_overrides(list(spec.overrides))}
    clash = {p.key for p in spec.params} & fixed_keys
    if clash:
        fail("overrides", "a searched parameter cannot also be fixed", sorted(clash))
    return spec


def _failer(path: Path):
    def fail(where: str, problem: str, value: object) -> None:
        raise SweepSpecError(f"{path}: {where or 'top level'}: {problem} (got {value!r})")
    return fail


def _known(fail, where: str, mapping: dict, allowed: set[str]) -> None:
    unknown = sorted(set(mapping) - allowed)
    if unknown:
        fail(f"{where}.{unknown[0]}" if where else unknown[0], f"unknown key; expected one of {sorted(allowed)}", unknown[0])


def _name(fail, name: object) -> str:
    if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
        fail("name", "expected letters, digits, '_' or '-' (it names files)", name)
    return name


def _objective(fail, metric: object) -> str:
    if not isinstance(metric, str) or not metric.startswith(OBJECTIVE_PREFIX):
        fail("objective", f"expected a validation metric named {OBJECTIVE_PREFIX}*; test metrics are never used for "
                          "selection", metric)
    return metric


def _one_of(fail, where: str, value: object, allowed: tuple) -> Any:
    if value not in allowed:
        fail(where, f"expected one of {list(allowed)}", value)
    return value


def _count(fail, where: str, value: object, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        fail(where, f"expected an integer >= {minimum}", value)
    return value


def _number(fail, where: str, value: object, integer: bool) -> float | int:
    kinds = (int,) if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, kinds):
        fail(where, "expected an integer" if integer else "expected a number", value)
    return value


def _param(fail, key: object, raw: object) -> ParamSpec:
    where = f"params.{key}"
    if not isinstance(key, str) or not key or "=" in key or key.startswith(("+", "~", "hydra.")):
        fail("params", "expected a Hydra override key such as loss.temperature", key)
    if not isinstance(raw, dict):
        fail(where, "expected a mapping with a type", raw)
    kind = _one_of(fail, f"{where}.type", raw.get("type"), tuple(PARAM_KEYS))
    _known(fail, where, raw, PARAM_KEYS[kind])
    if kind == "categorical":
        choices = raw.get("choices")
        if not isinstance(choices, list) or not choices or not all(isinstance(c, (str, int, float, bool)) for c in choices):
            fail(f"{where}.choices", "expected a non-empty list of scalars", choices)
        return ParamSpec(key, kind, choices=tuple(choices))
    integer = kind == "int"
    low, high = (_number(fail, f"{where}.{b}", raw.get(b), integer) for b in ("low", "high"))
    log = raw.get("log", False)
    if not isinstance(log, bool):
        fail(f"{where}.log", "expected true or false", log)
    if not low < high:
        fail(where, "expected low < high", (low, high))
    if log and low <= 0:
        fail(f"{where}.low", "a log distribution needs low > 0", low)
    step = raw.get("step")
    if step is not None and (_number(fail, f"{where}.step", step, integer) <= 0 or log):
        fail(f"{where}.step", "expected a step > 0, and no step with log: true", step)
    return ParamSpec(key, kind, low, high, log, step)


def _options(fail, where: str, raw: object, kinds: dict[str, set[str]]) -> dict[str, Any]:
    if not isinstance(raw, dict):
        fail(where, "expected a mapping with a name", raw)
    name = _one_of(fail, f"{where}.name", raw.get("name"), tuple(kinds))
    _known(fail, where, raw, kinds[name])
    for key, value in raw.items():
        if key != "name":
            _count(fail, f"{where}.{key}", value, minimum=0)
    return dict(raw)


def _heartbeat(fail, raw: object) -> dict[str, int]:
    if not isinstance(raw, dict):
        fail("heartbeat", "expected a mapping", raw)
    _known(fail, "heartbeat", raw, HEARTBEAT_KEYS)
    beat = {k: _count(fail, f"heartbeat.{k}", raw.get(k, d), minimum=1) for k, d in (("interval", 5), ("grace_period", 20))}
    if beat["grace_period"] <= beat["interval"]:
        fail("heartbeat.grace_period", "expected more than heartbeat.interval", beat["grace_period"])
    return beat


def _overrides(fail, raw: object) -> tuple[str, ...]:
    if not isinstance(raw, list) or not all(isinstance(o, str) for o in raw):
        fail("overrides", "expected a list of key=value Hydra overrides", raw)
    parser = OverridesParser.create()
    for text in raw:
        try:
            override = parser.parse_override(text)
        except OverrideParseException as error:
            fail("overrides", f"not a Hydra override: {error}", text)
        if override.is_sweep_override() or override.is_delete():
            fail("overrides", "a fixed override sets one value (search values under params)", text)
    return tuple(raw)
