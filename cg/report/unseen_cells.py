"""The systems of the unseen page and which runs fill each of their cells: Housekeep's split (one run per
seed) and the nested cross-validation (one run per outer fold and fold seed)."""
from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from cg.report.per_object import mean_ap
from cg.report.recipes import Recipe, consistent, recipe
from cg.report.runs import config_key, per_seed, select
from cg.report.stats import PairedTest, bootstrap_mean_ci, paired_test

ARCHS = [("ViT-H/14", "vit"), ("RN50", "rn50"), ("ConvNeXt-B", "convnext")]
ENSEMBLES = [("ensemble: mean of scores", "ensemble_mean"), ("ensemble: concatenated", "ensemble_concat")]
TEXT = {"protocol": "unseen", "features": "released_text"}
FOLDS = 5  # the nested cross-validation's outer folds
HOUSEKEEP = "None"  # protocol.split.folds as a run on Housekeep's split logs it
FREE = ("protocol.split.fold", "protocol.split.seed")  # what names a nested run's slot, not its recipe


@dataclass(frozen=True)
class System:
    """One row: what its runs set (method, model, experiment, labels) and how to run it."""

    label: str
    params: dict[str, str]
    selection: str = "val"
    archs: tuple[str, ...] = tuple(a for _, a in ARCHS)  # the columns it is run for
    nested: bool = False  # run in the nested cross-validation too
    selects_inside: bool = False  # its experiment file sets the selection and labels (the command repeats neither)

    @property
    def experiment(self) -> str | None:
        return self.params.get("experiment")

    def overrides(self, arch: str) -> str:
        if self.experiment:
            parts = [f"+experiment={self.experiment}"]
        elif self.params["method"] == "clipgraphs":
            parts = [f"model={self.params['model']}"]
        else:
            parts = [f"method={self.params['method']}"]
        parts += [f"{k}={v}" for k, v in self.params.items() if k not in ("method", "model", "experiment")
                  and not (k == "labels" and v == "released")]
        parts += [f"selection={self.selection}"] if self.selection != "val" and not self.selects_inside else []
        return " ".join([*parts, f"arch={arch}"])

    def command(self, arch: str, nested: bool = False) -> str:
        folds = f" protocol.split.folds={FOLDS} protocol.split.fold=F" if nested else ""
        return f"python -m cg.run {self.overrides(arch)}{folds}"


ALL = tuple(a for _, a in ARCHS + ENSEMBLES)
ZERO_SHOT = System("zero-shot CLIP", {"method": "zero_shot"}, archs=ALL, nested=True)
RECOMMENDED = System("anchored prototypes, mixed labels, recommended (`+experiment=ours_unseen`)",
                     {"method": "prototypes", "experiment": "ours_unseen"}, "cv_category", ALL, nested=True,
                     selects_inside=True)
SYSTEMS = [
    ZERO_SHOT,
    System("CLIPGraphs as published (gcn)", {"method": "clipgraphs", "model": "gcn"}, nested=True),
    System("no graph (mlp)", {"method": "clipgraphs", "model": "mlp"}),
    System("ours: residual GCN", {"method": "clipgraphs", "model": "gcn_residual"}),
    System("ours: propagation", {"method": "clipgraphs", "model": "propagation", "experiment": "ours_propagation"}),
    *(System("ours: learnable room nodes", {"method": "clipgraphs", "model": "room_nodes",
                                            "experiment": "ours_room_nodes"}, selection, nested=selection == "cv")
      for selection in ("val", "cv")),
    System("anchored prototypes", {"method": "prototypes"}, "val", ALL),
    System("anchored prototypes", {"method": "prototypes"}, "cv", nested=True),
    System("anchored prototypes", {"method": "prototypes"}, "cv_category"),
    System("anchored prototypes, mixed labels", {"method": "prototypes", "labels": "mixed"}, "cv"),
    RECOMMENDED,
    *(System(label, {"method": method}, selection, ALL if selection == "val" else System.archs,
             nested=selection == "cv")
      for label, method in (("WiSE-FT", "wise"), ("cache (Tip-Adapter)", "cache")) for selection in ("val", "cv")),
    System("anchored prototypes, Housekeep labels (one room)", {"method": "prototypes", "labels": "housekeep_top"}, "cv"),
    System("anchored prototypes, Housekeep labels (soft)", {"method": "prototypes", "labels": "housekeep_soft"}, "cv"),
]


def cell_recipe(system: System, arch: str, folds: object) -> Recipe:
    """The recipe of the cell's command (Housekeep's split for ``folds=HOUSEKEEP``, else the nested CV's)."""
    nested = [f"protocol.split.folds={FOLDS}"] if folds == FOLDS else []
    return recipe((*system.overrides(arch).split(), *nested))


def split_cell(runs: pd.DataFrame, defaults: dict, system: System, arch: str,
               folds: object) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(finished runs of ``system`` on ``arch`` under Housekeep's split (``folds=HOUSEKEEP``) or k folds, the runs
    with the cell's choices that changed something else in its command's config: other configurations)."""
    wanted = {**TEXT, "arch": arch, "protocol.split.folds": folds, **system.params}
    if system.params.get("method") != "zero_shot" and not system.selects_inside:  # else the recipe checks them
        wanted.setdefault("labels", "released")
        wanted["selection"] = system.selection
    if system.params.get("method") == "clipgraphs" and not system.experiment:
        wanted.update({k: v for k, v in defaults.items() if k not in wanted})  # the paper setting otherwise
    close = select(runs, **wanted)
    if not system.experiment and "params.experiment" in close:
        close = close[close["params.experiment"].isna()]  # an experiment file's runs are another row's
    # the whole config of the row's command, so a debugging run of the same choices stays out
    found = consistent(close, cell_recipe(system, arch, folds), free=FREE)
    return found, close.drop(found.index)


def housekeep_runs(runs: pd.DataFrame, defaults: dict, system: System, arch: str) -> pd.DataFrame:
    """The newest run of each seed on Housekeep's object split."""
    return per_seed(split_cell(runs, defaults, system, arch, HOUSEKEEP)[0])


def nested_runs(runs: pd.DataFrame, defaults: dict, system: System, arch: str) -> pd.DataFrame:
    """The newest run of each (fold seed, outer fold) of the nested cross-validation, among the runs of the
    newest run's configuration (the fold index aside)."""
    found = split_cell(runs, defaults, system, arch, FOLDS)[0]
    if found.empty:
        return found
    key = config_key(found.drop(columns=["params.protocol.split.fold"], errors="ignore"))
    found = found[key == key.iloc[-1]]
    slot = found[["params.protocol.split.seed", "params.protocol.split.fold"]].astype(str).agg("/".join, axis=1)
    return found[~slot.duplicated(keep="last")]


@dataclass(frozen=True)
class Versus:
    """A cell's gain over zero-shot: the paired test over objects of per-object AP averaged over runs."""

    test: PairedTest | None
    runs: int


def cached_ap(runs: pd.DataFrame, ap_cache: dict) -> tuple[pd.Series, int]:
    """:func:`cg.report.per_object.mean_ap` of ``runs``, read once per set of run ids into ``ap_cache``."""
    key = tuple(sorted(runs["run_id"])) if not runs.empty else ()
    if key not in ap_cache:
        ap_cache[key] = mean_ap(runs)
    return ap_cache[key]


def versus(runs: pd.DataFrame, zero: pd.DataFrame, ap_cache: dict) -> Versus:
    """Pair ``runs`` with zero-shot's runs by object (each side's per-object AP averaged over its runs)."""
    (a, found), (b, _) = cached_ap(runs, ap_cache), cached_ap(zero, ap_cache)
    return Versus(paired_test(a, b) if found and len(b) else None, found)


def interval(runs: pd.DataFrame, ap_cache: dict) -> tuple[float, float, float] | None:
    """(mAP, low, high): the mean over objects of each object's AP averaged over ``runs`` (seeds, or fold
    seeds), and the 95 % percentile bootstrap interval of that mean over the ``(n_objects,)`` values
    (:func:`cg.report.stats.bootstrap_mean_ci`, seeded); None when no run logged per-object APs."""
    ap, found = cached_ap(runs, ap_cache)
    if not found:
        return None
    values = ap.to_numpy(dtype=float)
    return (float(values.mean()), *bootstrap_mean_ci(values))
