"""The reports of ``python -m cg.report``: a store's runs read once, every page built from them, the pages and
their figures written into a folder (and nothing else there touched)."""
from __future__ import annotations

from importlib import resources
from pathlib import Path

import yaml
from tqdm import tqdm

from cg.errors import UserError
from cg.outputs import write_atomically
from cg.report import ablations, baselines, comparison, images, index, significance, sweeps, unseen
from cg.report.defaults import paper_defaults
from cg.report.page import Inputs, Page, render
from cg.report.runs import load_runs, parent_runs, split_sweeps, unfinished
from cg.tracking.store import open_store

MANIFEST = ".cg-report"  # the names of the files the last run wrote into its --out folder

BUILDERS = (baselines.build, images.build, comparison.build, unseen.build, ablations.build, sweeps.build,
            significance.build)


def inputs(tracking_uri: str, experiment: str) -> Inputs:
    open_store(tracking_uri, experiment, create=False)  # ends the runs of dead processes before they are counted
    runs = load_runs(tracking_uri, experiment)
    plain, trials = split_sweeps(runs)
    paper = yaml.safe_load(resources.files("cg.report").joinpath("paper.yaml").read_text())
    return Inputs(plain, trials, parent_runs(runs), paper, paper_defaults(), unfinished(tracking_uri, experiment))


def write(out: Path, pages: list[Page], given: Inputs) -> None:
    """Write the pages, their figures and the index; files this command wrote before and no longer writes
    (a figure of a study gone from the store) are removed, and nothing else in ``out`` is touched."""
    files = {name: data for page in pages for name, data in page.figures.items()}
    files.update({page.name: render(page, given.parents, given.unfinished).encode() for page in pages})
    files["README.md"] = index.build(pages, given.unfinished).encode()
    written_before = _manifest(out)
    foreign = sorted(name for name in files if (out / name).exists() and name not in written_before)
    if foreign:
        raise UserError(f"--out {out}: {', '.join(foreign)} already exist and were not written by cg.report; "
                        "expected a new folder or one that cg.report wrote")
    try:
        # claimed first, so that a run stopped halfway (Ctrl-C, a full disk) leaves no file the next one refuses
        _write_manifest(out, written_before | set(files))
        for stale in sorted(written_before - set(files)):
            (out / stale).unlink(missing_ok=True)
        for name, data in sorted(files.items()):
            write_atomically(out / name, data)  # a page is the old one or the new one, never cut short
            print(f"wrote {out / name}")
        _write_manifest(out, set(files))
    except OSError as error:
        raise UserError(f"--out {out}: cannot write there ({error.strerror}: {error.filename})") from None


def _write_manifest(out: Path, names: set[str]) -> None:
    write_atomically(out / MANIFEST, "".join(f"{name}\n" for name in sorted(names)).encode())


def _manifest(out: Path) -> set[str]:
    """The files the last ``cg.report`` wrote into ``out`` (plain names, nothing outside ``out``)."""
    path = out / MANIFEST
    names = path.read_text().split() if path.is_file() else []
    return {name for name in names if Path(name).name == name and not name.startswith(".")}


def build_reports(tracking_uri: str, experiment: str, out: Path) -> None:
    """Every page of ``experiment``'s runs in the store at ``tracking_uri``, written into ``out``."""
    given = inputs(tracking_uri, experiment)
    pages = []  # ~40 s on the main job's store: a terminal sees which page is being built
    with tqdm(BUILDERS, desc="cg.report", unit="page", disable=None) as bar:
        for build in bar:
            bar.set_postfix_str(build.__module__.rsplit(".", 1)[-1])
            pages.append(build(given))
    write(out, pages, given)
