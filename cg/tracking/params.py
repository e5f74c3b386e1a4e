"""What a run is called and which params it logs: the config groups its method reads, and nothing else.

A method names the groups it reads (``method.groups``; a features option adds its own, e.g. ``extract`` for
image stores). A run logs the chosen option of each of those groups, the labels that name it (``seed``,
``experiment``, ...), and their flattened values without Hydra's ``_target_``/``_partial_`` keys and without
machine paths. Reports compare runs on exactly these params (``cg.report.recipes``).
"""
from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

LABELS = ("experiment", "ablation", "debug")  # group choices that name a run's recipe, not an axis it reads
BOOKKEEPING = ("method.name", "method.prepare", "method.groups", "features.groups")
MACHINE_PATHS = ("extract.cache_dir",)  # where a cache lives changes nothing a run computes
NAME_AXES = ("features", "protocol", "inference", "loss", "edges", "sampling", "model")  # shown when not default


def flatten(cfg: DictConfig | dict) -> dict[str, object]:
    """The resolved config as ``{"dotted.key": value}``, lists kept whole."""
    flat: dict[str, object] = {}

    def walk(node, prefix: str) -> None:
        for key, value in node.items():
            name = f"{prefix}{key}"
            if isinstance(value, dict):
                walk(value, name + ".")
            else:
                flat[name] = value

    walk(OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else cfg, "")
    return flat


def read_groups(cfg: DictConfig) -> list[str]:
    """The config groups ``cfg.method`` reads, its own first."""
    groups = ["method", *cfg.method.groups]
    if "features" in groups:
        groups += [g for g in cfg.features.groups if g not in groups]
    return groups


def run_params(cfg: DictConfig, choices: dict[str, str]) -> dict[str, object]:
    """The params of a run of ``cfg`` (composed with these group ``choices``)."""
    groups = read_groups(cfg)
    values = {key: value for key, value in flatten(cfg).items()
              if key.split(".")[0] in groups and not key.endswith(("._target_", "._partial_"))
              and not key.startswith(BOOKKEEPING) and key not in MACHINE_PATHS}
    named = {key: choices[key] for key in (*groups, *LABELS) if key in choices}
    data = {"images": cfg.images} if "extract" in groups else {}
    return {**named, "seed": cfg.seed, **data, **values}


def run_name(cfg: DictConfig, choices: dict[str, str], defaults: dict[str, str]) -> str:
    """``gcn·vit·s0``, ``triplet+binary+mlp·vit·s0``, ``ours_propagation·vit·s1``, ``zero_shot·rn50·s0``,
    ``baseline·glove``: what sets the run apart from the paper setting, its backbone and its seed."""
    method = choices.get("method", cfg.method.name)
    if method == "baseline":
        return f"baseline·{choices.get('encoder', '?')}"
    axes = [g for g in NAME_AXES if g in read_groups(cfg)]
    changed = [choices[g] for g in axes if g in choices and choices[g] != defaults.get(g)]
    if "experiment" in choices:
        head = [choices["experiment"]]
    elif method == "clipgraphs":
        head = changed + ([choices["model"]] if "model" in choices and choices["model"] not in changed else [])
    else:
        head = [method, *changed]
    return "·".join(["+".join(head), choices.get("arch", "?"), f"s{cfg.seed}"])
