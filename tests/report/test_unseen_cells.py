"""The unseen page's rows (``cg.report.unseen_cells``): the command each row tells a user to run, the main job
running every cell of the page, and which runs fill a cell of the nested cross-validation."""
import re
from pathlib import Path

import pandas as pd
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.override_parser.overrides_parser import OverridesParser

from cg.report.unseen_cells import RECOMMENDED, SYSTEMS, TEXT, ZERO_SHOT, System, nested_runs
from tests.conftest import ROOT

# what a run of a cell may set besides its choices: the seed or fold, and what the run shows while it runs
RUN_TO_RUN = {"seed", "protocol.split.fold", "train.progress", "train.tsne", "tracking.figures"}


def test_each_rows_command_names_what_sets_it_apart():
    housekeep_top = next(s for s in SYSTEMS if s.label.endswith("Housekeep labels (one room)"))
    assert housekeep_top.command("vit") == "python -m cg.run method=prototypes labels=housekeep_top selection=cv arch=vit"
    released = System("released labels", {"method": "prototypes", "labels": "released"}, "cv")
    assert released.command("rn50") == "python -m cg.run method=prototypes selection=cv arch=rn50"  # the default
    assert RECOMMENDED.command("convnext", nested=True) == \
        "python -m cg.run +experiment=ours_unseen arch=convnext protocol.split.folds=5 protocol.split.fold=F"
    assert SYSTEMS[1].command("vit") == "python -m cg.run model=gcn arch=vit" and ZERO_SHOT.command("vit") == \
        "python -m cg.run method=zero_shot arch=vit"


def _script_jobs(script: Path) -> set[tuple[frozenset, bool]]:
    """The jobs of the main job's unseen section: per job, its choices (the run-to-run ones dropped) and whether it
    is a fold of the nested cross-validation."""
    text = script.read_text()
    variables = dict(re.findall(r'^(\w+)="?([^"#\n]*?)"?\s*(?:#.*)?$', text, flags=re.M))
    jobs = set()
    for line in re.findall(r"python -m cg.run -m (.*)", text):
        tokens = re.sub(r"\$(\w+)", lambda m: variables[m.group(1)], line.split("#")[0]).split()
        (expanded,) = BasicSweeper.split_arguments(OverridesParser.create().parse_overrides(tokens), None)
        for job in expanded:  # the multirun's jobs, as Hydra's basic sweeper makes them
            kept = {t for t in job if t.split("=")[0] not in RUN_TO_RUN and t != "selection=val"}
            jobs.add((frozenset(kept - {"protocol.split.folds=5"}), "protocol.split.folds=5" in kept))
    return jobs


def test_the_main_job_runs_every_cell_of_the_page_and_nothing_else():
    cells = {(frozenset(s.overrides(arch).split()), nested) for s in SYSTEMS for arch in s.archs
             for nested in ((False, True) if s.nested else (False,))}
    ran = _script_jobs(ROOT / "scripts" / "unseen.sh")
    assert cells - ran == set(), "cells the main job does not run"
    assert ran - cells == set(), "runs of the main job no cell reads"


def test_a_nested_cell_keeps_its_newest_configuration_and_the_newest_run_of_each_fold():
    cell = {f"params.{k}": v for k, v in {**TEXT, "arch": "vit", "method": "zero_shot", "protocol.split.folds": "5",
                                          "protocol.split.seed": "0"}.items()}
    # five folds logged before runs logged their precision, then three runs of a configuration that logs it
    older = [{**cell, "params.protocol.split.fold": str(fold), "metrics.test_mAP": 0.1} for fold in range(5)]
    newer = [{**cell, "params.protocol.split.fold": fold, "params.train.precision": "fp32", "metrics.test_mAP": m}
             for fold, m in (("0", 0.2), ("1", 0.3), ("1", 0.4))]
    found = nested_runs(pd.DataFrame(older + newer), {}, ZERO_SHOT, "vit")
    assert found["metrics.test_mAP"].tolist() == [0.2, 0.4]  # the older configuration's folds never mix in
