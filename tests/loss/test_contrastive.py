"""Each loss against a value computed by hand on a tiny 2-D example, plus gradients and validation."""
from __future__ import annotations

import math

import pytest
import torch

from cg.loss import clipgraphs_loss, infonce_loss, margin_loss, npair_loss, triplet_loss

# B = 1, K = 2, D = 2, none of unit length (a loss that skips a normalisation sees other similarities):
# cos(a, p) = 0.6, cos(a, n1) = 0, cos(a, n2) = -1/sqrt(2)
ANCHOR = torch.tensor([[2.0, 0.0]])
POSITIVE = torch.tensor([[3.0, 4.0]])
NEGATIVES = torch.tensor([[[0.0, 2.0], [-1.0, 1.0]]])
WEIGHT = torch.tensor([0.5])
S_POS, S_N1, S_N2 = 0.6, 0.0, -1 / math.sqrt(2)


def _call(fn, **kwargs) -> float:
    return float(fn(ANCHOR, POSITIVE, NEGATIVES, WEIGHT, **kwargs))


def test_clipgraphs_loss_eq1() -> None:
    t = 0.5
    expected = -math.exp(-0.5) * math.log(math.exp(S_POS / t) / (math.exp(S_N1 / t) + math.exp(S_N2 / t)))
    assert _call(clipgraphs_loss, temperature=t) == pytest.approx(expected, rel=1e-6)


def test_infonce_loss_plain_and_weighted() -> None:
    t = 0.5
    plain = -math.log(math.exp(S_POS / t) / (math.exp(S_POS / t) + math.exp(S_N1 / t) + math.exp(S_N2 / t)))
    assert _call(infonce_loss, temperature=t) == pytest.approx(plain, rel=1e-6)
    assert _call(infonce_loss, temperature=t, weighted=True) == pytest.approx(math.exp(-0.5) * plain, rel=1e-6)


def test_triplet_loss() -> None:
    expected = (max(0.0, 1.0 - S_POS + S_N1) + max(0.0, 1.0 - S_POS + S_N2)) / 2
    assert _call(triplet_loss, margin=1.0) == pytest.approx(expected, rel=1e-6)
    assert expected == pytest.approx(0.2)


def test_margin_loss() -> None:
    expected = (1 - S_POS) + (max(0.0, S_N1 + 0.5) + max(0.0, S_N2 + 0.5)) / 2
    assert _call(margin_loss, margin=-0.5) == pytest.approx(expected, rel=1e-6)
    assert expected == pytest.approx(0.65)


def test_npair_loss_normalised_and_raw() -> None:
    t = 0.5
    expected = math.log(1 + math.exp((S_N1 - S_POS) / t) + math.exp((S_N2 - S_POS) / t))
    assert _call(npair_loss, temperature=t) == pytest.approx(expected, rel=1e-6)
    assert _call(npair_loss, temperature=t) == pytest.approx(_call(infonce_loss, temperature=t), rel=1e-6)
    # raw dot products: a.p = 6, a.n1 = 0, a.n2 = -2
    raw = math.log(1 + math.exp(-6.0) + math.exp(-8.0))
    assert _call(npair_loss, temperature=1.0, normalize=False) == pytest.approx(raw, rel=1e-6)


HYPER = {
    "clipgraphs": {"temperature": 0.1},
    "infonce": {"temperature": 0.1, "weighted": True},
    "triplet": {"margin": 3.0},
    "margin": {"margin": -1.5},
    "npair": {"temperature": 0.1},
}


LOSSES = {"clipgraphs": clipgraphs_loss, "infonce": infonce_loss, "triplet": triplet_loss,
          "margin": margin_loss, "npair": npair_loss}


@pytest.mark.parametrize("name", sorted(LOSSES))
def test_mean_over_batch_and_gradients(name: str) -> None:
    gen = torch.Generator().manual_seed(0)
    anchor = torch.randn(4, 3, generator=gen, requires_grad=True)
    positive = torch.randn(4, 3, generator=gen, requires_grad=True)
    negatives = torch.randn(4, 5, 3, generator=gen, requires_grad=True)
    weight = torch.rand(4, generator=gen)
    fn, kwargs = LOSSES[name], HYPER[name]
    loss = fn(anchor, positive, negatives, weight, **kwargs)
    assert loss.dim() == 0
    with torch.no_grad():
        rows = [fn(anchor[i, None], positive[i, None], negatives[i, None], weight[i, None], **kwargs) for i in range(4)]
    assert loss.item() == pytest.approx(torch.stack(rows).mean().item(), rel=1e-5)
    loss.backward()
    for tensor in (anchor, positive, negatives):
        assert torch.isfinite(tensor.grad).all() and tensor.grad.abs().sum() > 0


@pytest.mark.parametrize("name", sorted(LOSSES))
def test_every_loss_reads_cosines_only(name: str) -> None:
    """Rescaling each embedding (anchor, positive, every negative by its own factor) leaves the loss unchanged."""
    gen = torch.Generator().manual_seed(1)
    anchor, positive, negatives = torch.randn(4, 3, generator=gen), torch.randn(4, 3, generator=gen), torch.randn(4, 5, 3, generator=gen)
    weight = torch.rand(4, generator=gen)
    fn, kwargs = LOSSES[name], HYPER[name]
    scaled = (anchor * torch.tensor([3.0, 0.2, 7.0, 1.5])[:, None], positive * 4.0,
              negatives * torch.linspace(0.1, 9.0, 20).view(4, 5, 1))
    assert fn(*scaled, weight, **kwargs).item() == pytest.approx(fn(anchor, positive, negatives, weight, **kwargs).item(), rel=1e-5)


@pytest.mark.parametrize("name", ["clipgraphs", "infonce", "npair"])
def test_stable_at_tiny_temperature(name: str) -> None:
    loss = LOSSES[name](ANCHOR, POSITIVE, NEGATIVES, WEIGHT, temperature=1e-4)
    assert torch.isfinite(loss)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_temperature_must_be_positive(bad: float) -> None:
    for fn in (clipgraphs_loss, infonce_loss, npair_loss):
        with pytest.raises(ValueError, match="temperature"):
            fn(ANCHOR, POSITIVE, NEGATIVES, WEIGHT, temperature=bad)


BAD_SHAPES = [  # (anchor, positive, negatives, pos_weight), the word the error must name; one fault each
    ((ANCHOR, POSITIVE, torch.zeros(1, 2, 3), WEIGHT), "negatives"),  # D
    ((ANCHOR, POSITIVE, torch.zeros(2, 2, 2), WEIGHT), "negatives"),  # B
    ((ANCHOR, POSITIVE, torch.zeros(1, 2), WEIGHT), "negatives"),  # not (B, K, D)
    ((ANCHOR, torch.zeros(2, 2), NEGATIVES, WEIGHT), "positive"),
    ((ANCHOR[0], POSITIVE[0], NEGATIVES, WEIGHT), "anchor"),  # (D,) twice: not (B, D)
    ((ANCHOR, POSITIVE, torch.zeros(1, 0, 2), WEIGHT), "K >= 1"),
    ((ANCHOR, POSITIVE, NEGATIVES, torch.zeros(2)), "pos_weight"),
    ((ANCHOR, POSITIVE, NEGATIVES, torch.zeros(1, 1)), "pos_weight"),
]


@pytest.mark.parametrize("name", sorted(LOSSES))
def test_every_loss_checks_shapes(name: str) -> None:
    fn, kwargs = LOSSES[name], HYPER[name]
    for bad, message in BAD_SHAPES:
        with pytest.raises(ValueError, match=message):
            fn(*bad, **kwargs)


@pytest.mark.parametrize("name", sorted(LOSSES))
def test_one_negative_is_enough(name: str) -> None:
    one = NEGATIVES[:, :1]  # n1 alone: cos 0
    loss = LOSSES[name](ANCHOR, POSITIVE, one, WEIGHT, **HYPER[name])
    expected = {  # each formula with K = 1, s+ = 0.6, s- = 0
        "clipgraphs": -math.exp(-0.5) * (S_POS - S_N1) / 0.1,
        "infonce": math.exp(-0.5) * math.log(1 + math.exp((S_N1 - S_POS) / 0.1)),
        "triplet": max(0.0, 3.0 - S_POS + S_N1),
        "margin": (1 - S_POS) + max(0.0, S_N1 + 1.5),
        "npair": math.log(1 + math.exp((S_N1 - S_POS) / 0.1)),
    }[name]
    assert loss.item() == pytest.approx(expected, rel=1e-5, abs=1e-7)


def test_shape_validation() -> None:
    with pytest.raises(ValueError, match="K >= 1"):
        clipgraphs_loss(ANCHOR, POSITIVE, torch.zeros(1, 0, 2), WEIGHT, temperature=0.1)
    with pytest.raises(ValueError, match="negatives"):
        triplet_loss(ANCHOR, POSITIVE, torch.zeros(1, 2, 3), margin=0.5)
    with pytest.raises(ValueError, match="positive"):
        margin_loss(ANCHOR, torch.zeros(2, 2), NEGATIVES, margin=0.5)
    with pytest.raises(ValueError, match="pos_weight"):
        clipgraphs_loss(ANCHOR, POSITIVE, NEGATIVES, torch.zeros(2), temperature=0.1)
    with pytest.raises(ValueError, match="pos_weight"):
        infonce_loss(ANCHOR, POSITIVE, NEGATIVES, temperature=0.1, weighted=True)
