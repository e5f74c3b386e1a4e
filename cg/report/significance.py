"""reports/significance.md: H1-H3 as paired tests over objects on the per-object AP of the runs."""
from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from cg.report import images, unseen
from cg.report.baselines import CLIP_TEXT, LABELS, TABLE1_COMMAND, best_encoder, encoder_runs
from cg.report.comparison import ours
from cg.report.markdown import signed, table
from cg.report.page import Inputs, Page, used_runs
from cg.report.per_object import ARTIFACT, mean_ap
from cg.report.stats import LEVEL, RESAMPLES, SEED, PairedTest, paired_test

TEST = "Wilcoxon signed-rank, two-sided"
COLUMNS = ["hypothesis", "A", "B", "paired on", "runs A/B", "n pairs", "non-zero", "mean AP A", "mean AP B",
           "Δ = A − B", "95% CI of Δ", "CI excludes 0", "W", "p", "test"]
TEXT_CLIPGRAPHS = "python -m cg.run arch={arch}"


@dataclass(frozen=True)
class System:
    """One side of a comparison: the runs whose per-object AP (averaged over seeds) it stands for."""

    label: str
    runs: pd.DataFrame
    fill: str  # the command that makes such runs


@dataclass(frozen=True)
class Comparison:
    hypothesis: str
    a: System
    b: System
    objects: str  # which objects are paired, in words


def encoder(runs: pd.DataFrame, enc: str | None, prefix: str = "") -> System:
    name = "-" if enc is None else LABELS[enc]
    return System(f"{prefix}{name}", pd.DataFrame() if enc is None else encoder_runs(runs, enc), TABLE1_COMMAND)


def h1(inputs: Inputs) -> list[Comparison]:
    clip = encoder(inputs.runs, best_encoder(inputs.runs, CLIP_TEXT), "CLIP text, best of Table I: ")
    return [Comparison("H1", clip, encoder(inputs.runs, other), "all objects (Table I)") for other in ("roberta", "glove")]


def untuned_image(inputs: Inputs, name: str, arch: str) -> System:
    """Table II's zero-shot CLIP image features of one backbone."""
    runs = images.image_runs(inputs.runs, inputs.defaults, "zero_shot", "nodes", arch)
    return System(images.label(f"untuned CLIP image, {name} (Table II)", runs), runs,
                  images.COMMANDS["zero_shot"].format(arch=arch))


def h2(inputs: Inputs) -> list[Comparison]:
    return [Comparison("H2", untuned_image(inputs, name, arch), encoder(inputs.runs, arch, "CLIP text (Table I): "),
                       "seen-split test objects") for name, arch in images.ARCHS]


def text_pair(inputs: Inputs, name: str, arch: str) -> Comparison:
    trained = unseen.cell_runs(inputs.runs, inputs.defaults, arch, "clipgraphs", "gcn")
    untrained = unseen.cell_runs(inputs.runs, inputs.defaults, arch, "zero_shot", None)
    return Comparison("H3 (i)", System(f"CLIPGraphs (gcn), {name}, text", trained, TEXT_CLIPGRAPHS.format(arch=arch)),
                      System(f"zero-shot CLIP, {name}, text", untrained, unseen.command(arch, "zero_shot", None)),
                      "unseen test objects")


def image_pair(inputs: Inputs, name: str, arch: str) -> Comparison:
    trained = images.image_runs(inputs.runs, inputs.defaults, "clipgraphs", "nodes", arch)
    return Comparison(
        "H3 (i)",
        System(images.label(f"CLIPGraphs, {name} (Table III)", trained), trained,
               images.COMMANDS["clipgraphs"].format(arch=arch, inference="nodes")),
        untuned_image(inputs, name, arch), "seen-split test objects")


def h3_backbones(inputs: Inputs) -> list[Comparison]:
    """(i) CLIPGraphs against the same untrained CLIP features, per backbone: text always, images where run."""
    text = [text_pair(inputs, name, arch) for name, arch in unseen.ARCHS]
    image = [image_pair(inputs, name, arch) for name, arch in images.ARCHS]
    ran = any(not (c.a.runs.empty and c.b.runs.empty) for c in image)
    return text + (image if ran else [])


def h3_baselines(inputs: Inputs) -> list[Comparison]:
    """(ii) against the best language encoder and (iii) GPT-3, on the objects both sides were scored on."""
    chosen = ours(inputs)
    mine = (System("CLIPGraphs (Table V row)", pd.DataFrame(), TEXT_CLIPGRAPHS.format(arch="vit")) if chosen is None
            else System(chosen.label, chosen.runs, ""))
    best = encoder(inputs.runs, best_encoder(inputs.runs), "best language encoder: ")
    gpt = System("GPT-3", encoder_runs(inputs.runs, "gpt3"), "python -m cg.run method=baseline encoder=gpt3")
    return [Comparison("H3 (ii)", mine, best, "CLIPGraphs' test objects"),
            Comparison("H3 (iii)", mine, gpt, "test objects GPT-3 covers")]


def result_cells(test: PairedTest) -> dict:
    low, high = test.ci
    return {"n pairs": str(test.n), "non-zero": str(test.nonzero), "mean AP A": f"{test.mean_a:.3f}",
            "mean AP B": f"{test.mean_b:.3f}", "Δ = A − B": signed(test.mean_diff),
            "95% CI of Δ": f"[{signed(low)}, {signed(high)}]", "CI excludes 0": "yes" if low > 0 or high < 0 else "no",
            "W": "-" if pd.isna(test.statistic) else f"{test.statistic:.1f}",
            "p": "-" if pd.isna(test.p) else f"{test.p:.3g}"}


def why_missing(side: str, system: System, found: int) -> str | None:
    if system.runs.empty:
        return f"{side} has no finished runs" + (f" (`{system.fill}`)" if system.fill else "")
    if found == 0:
        return f"{side}'s runs have no `{ARTIFACT}` artifact (rerun them)"
    return None


def key(system: System) -> tuple[str, ...]:
    return tuple(sorted(system.runs["run_id"])) if not system.runs.empty else ()


def row(comparison: Comparison, ap: dict) -> tuple[dict, str | None]:
    """One table row and, when it cannot be tested, why."""
    (a, found_a), (b, found_b) = ap[key(comparison.a)], ap[key(comparison.b)]
    cells = {"hypothesis": comparison.hypothesis, "A": comparison.a.label, "B": comparison.b.label,
             "paired on": comparison.objects, "runs A/B": f"{found_a}/{found_b}", "test": TEST}
    reasons = [r for r in (why_missing("A", comparison.a, found_a), why_missing("B", comparison.b, found_b)) if r]
    test = None if reasons else paired_test(a, b)
    if test is None and not reasons:
        reasons = [f"A's {len(a)} objects and B's {len(b)} objects do not overlap"]
    if test is not None and test.nonzero == 0:
        reasons = ["every paired difference is zero, so the signed-rank test is undefined (W and p shown as -)"]
    cells.update(result_cells(test) if test is not None else {})
    why = f"{comparison.hypothesis}, A = {comparison.a.label}, B = {comparison.b.label}: " + "; ".join(reasons) + "."
    return cells, why if reasons else None


def method_text() -> str:
    return (
        "## Method\n\n"
        f"Each row pairs two systems by object name over `{ARTIFACT}` (column `ap`, one value per object; "
        "a system with several seeds, or an object scored on several images, is averaged per object first). "
        f"Test: {TEST}, `scipy.stats.wilcoxon(A - B, alternative='two-sided', zero_method='wilcox', method='auto')`: "
        "zero differences are dropped (`non-zero` counts the pairs ranked), the p-value is exact up to 50 pairs "
        "and the normal approximation above; W is the smaller of the positive and negative rank sums. "
        f"95% CI: percentile bootstrap of the mean difference over objects, {RESAMPLES:,} resamples with "
        f"replacement from `numpy.random.default_rng({SEED})` (interval at level {LEVEL:g}); "
        "seed-to-seed variation is not in it. No correction for multiple comparisons.\n"
    )


def build(inputs: Inputs) -> Page:
    comparisons = h1(inputs) + h2(inputs) + h3_backbones(inputs) + h3_baselines(inputs)
    systems = {key(s): s for c in comparisons for s in (c.a, c.b)}
    ap = {k: mean_ap(s.runs) for k, s in systems.items()}  # each run set read once
    rows, missing = [], []
    for comparison in comparisons:
        cells, why = row(comparison, ap)
        rows.append(cells)
        missing += [why] if why else []
    sections = [
        "Paired tests over objects for the paper's hypotheses H1-H3 (H4, robustness to unseen noisy "
        "backgrounds, is qualitative in the paper and not tested here). A row without numbers is listed "
        "under missing cells with the reason.\n",
        method_text(),
        "## Tests\n",
        table([{c: r.get(c, "-") for c in COLUMNS} for r in rows]),
    ]
    return Page("significance.md", "Significance: H1-H3 as paired tests over objects",
                "H1-H3: Wilcoxon signed-rank tests and bootstrap CIs over objects",
                used_runs([s.runs for s in systems.values()]), sections, missing)
