"""The torch t-SNE against its definition and against scikit-learn's exact t-SNE (the same schedule)."""
import math

import numpy as np
import pytest
import torch
from sklearn.manifold import TSNE

from cg.evaluate.tsne import affinities, conditional_affinities, kl_divergence, kl_gradient, tsne


def correlated(seed: int, n: int = 90, d: int = 48) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randn(n, d, generator=g) @ torch.randn(d, d, generator=g).tril()


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
@pytest.mark.parametrize("perplexity", [5.0, 30.0])
def test_each_row_has_the_asked_perplexity_at_any_scale(scale, perplexity):
    rows = conditional_affinities(correlated(0) * scale, perplexity)
    entropy = -(rows * rows.clamp_min(1e-300).log()).sum(dim=1)
    torch.testing.assert_close(entropy, torch.full((90,), math.log(perplexity), dtype=torch.float64))
    assert rows.diagonal().abs().max() == 0 and torch.allclose(rows.sum(dim=1), torch.ones(90, dtype=torch.float64))


def test_joint_probabilities_are_symmetric_and_sum_to_one():
    p = affinities(correlated(1), 10.0)
    torch.testing.assert_close(p, p.T)
    assert abs(p.sum().item() - 1) < 1e-9 and p.diagonal().abs().max() == 0


def test_the_gradient_is_the_kl_divergences():
    p = affinities(correlated(2, n=20), 5.0)
    y = torch.randn(20, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(2))
    y.requires_grad_(True)
    kl_divergence(p, y).backward()
    torch.testing.assert_close(kl_gradient(p, y.detach()), y.grad)


def test_it_reaches_scikit_learns_exact_divergence():
    """t-SNE is chaotic (a thread count moves a layout's KL by ~10 %): compared over four data sets."""
    ratios = []
    for seed in range(1, 5):
        x = correlated(seed)
        p = affinities(x, 20.0)
        reference = TSNE(2, perplexity=20.0, init="pca", method="exact", random_state=0).fit(x.numpy()).kl_divergence_
        layout = tsne(x, 20.0).double()
        ratios.append(kl_divergence(p, layout).item() / reference)
        scrambled = layout[torch.randperm(90, generator=torch.Generator().manual_seed(seed))]
        assert kl_divergence(p, scrambled).item() > 2 * reference  # the measure tells layouts apart
    assert max(ratios) < 1.15 and np.mean(ratios) < 1.05, ratios


def test_separated_clusters_stay_apart_and_the_layout_is_deterministic():
    g = torch.Generator().manual_seed(3)
    centres = torch.randn(4, 32, generator=g) * 4
    x = torch.cat([c + torch.randn(25, 32, generator=g) for c in centres])
    y = tsne(x, 15.0)
    distances = torch.cdist(y, y).fill_diagonal_(math.inf)
    labels = np.repeat(np.arange(4), 25)
    assert (labels[distances.argmin(dim=1).numpy()] == labels).all()
    assert torch.equal(y, tsne(x, 15.0)) and y.shape == (100, 2) and y.dtype == torch.float32


def test_identical_rows_give_finite_points():
    """A collapsed model embeds every node alike: its figure shows them at one point, not NaN."""
    y = tsne(torch.ones(12, 8), 3.0)
    assert torch.isfinite(y).all() and y.shape == (12, 2)
