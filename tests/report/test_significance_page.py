"""The significance page's numbers, recomputed here from the store's arrays with scipy and numpy directly."""
import numpy as np
import pandas as pd
from scipy.stats import wilcoxon

from tests.report.pages_store import AP, GCN_VIT, GPT3, OBJECTS, TEST_OBJECTS, ZERO_VIT, cells

def bootstrap(diff, resamples=10_000, seed=0):
    rng = np.random.default_rng(seed)
    means = np.array([diff[i].mean() for i in rng.integers(0, len(diff), size=(resamples, len(diff)))])
    return np.percentile(means, [2.5, 97.5])


def signed(x):
    return f"{x:+.3f}".replace("-0.000", "+0.000")  # the page never shows a negative zero


def expected(a: pd.Series, b: pd.Series) -> dict:
    """The cells a row must hold: pairs by object name, in name order (the bootstrap depends on the order)."""
    common = sorted(set(a.index) & set(b.index))
    diff = a[common].to_numpy() - b[common].to_numpy()
    result = wilcoxon(diff, alternative="two-sided")
    low, high = bootstrap(diff)
    return {"n pairs": str(len(diff)), "Δ = A − B": signed(diff.mean()), "95% CI of Δ": f"[{signed(low)}, {signed(high)}]",
            "W": f"{result.statistic:.1f}", "p": f"{result.pvalue:.3g}", "test": "Wilcoxon signed-rank, two-sided"}


def significance_row(page, a, b):
    header = cells(page, "hypothesis")
    for line in page.splitlines():
        row = dict(zip(header, [c.strip() for c in line.strip().strip("|").split("|")]))
        if row.get("A") == a and row.get("B") == b:
            return row
    raise AssertionError(f"no row {a} vs {b}")


def test_significance_against_scipy(report):
    page = (report / "significance.md").read_text()
    table1 = {enc: pd.Series(ap, index=OBJECTS) for enc, ap in AP.items()}
    h1 = significance_row(page, "CLIP text, best of Table I: RN50", "RoBERTa")
    want = expected(table1["rn50"], table1["roberta"])
    assert {k: h1[k] for k in want} == want
    ours = pd.DataFrame(GCN_VIT, columns=TEST_OBJECTS).mean()  # per object, averaged over seeds
    h3 = significance_row(page, "CLIPGraphs (gcn), ViT-H/14, text", "zero-shot CLIP, ViT-H/14, text")
    want = expected(ours, pd.Series(ZERO_VIT, index=TEST_OBJECTS))
    assert {k: h3[k] for k in want} == want
    gpt = significance_row(page, "CLIPGraphs on text features, unseen categories, ViT-H/14 (NOT comparable)", "GPT-3")
    want = expected(ours, pd.Series(GPT3))
    assert want["n pairs"] == "4" and {k: gpt[k] for k in want} == want
    assert "scipy.stats.wilcoxon" in page and "default_rng(0)" in page
