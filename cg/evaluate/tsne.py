"""Exact t-SNE (van der Maaten & Hinton, 2008) in torch, for the figures of a few hundred nodes.

The schedule is scikit-learn's ``TSNE(init="pca", method="exact", learning_rate="auto")``: PCA start scaled
to a standard deviation of 1e-4, early exaggeration 12 for 250 steps at momentum 0.5, then momentum 0.8,
per-coordinate gains (momentum and gains restart between the two phases). At this size the whole
``(n, n)`` problem is a few small products a step: 1000 steps take less time than importing scikit-learn.
"""
from __future__ import annotations

import math

import torch
from torch import Tensor

EXAGGERATION, EXAGGERATED_STEPS = 12.0, 250


def conditional_affinities(x: Tensor, perplexity: float, iterations: int = 100) -> Tensor:
    """Row-stochastic ``(n, n)``: row i is the Gaussian ``p_j|i`` over the other rows of ``x (n, D)`` whose
    entropy is ``log(perplexity)`` (its precision found by bisection, on all rows at once); the diagonal is 0."""
    x = x.double()
    distances = torch.cdist(x, x).pow(2)
    distances.fill_diagonal_(math.inf)
    low = torch.full((len(x), 1), -50.0, dtype=x.dtype)  # log precision, bracketing any scale of distances
    high = torch.full_like(low, 50.0)
    target = math.log(perplexity)
    for _ in range(iterations):
        middle = (low + high) / 2
        conditional = torch.softmax(-distances * middle.exp(), dim=1)
        entropy = -(conditional * conditional.clamp_min(1e-300).log()).sum(dim=1, keepdim=True)
        too_flat = entropy > target  # a higher precision sharpens the row
        low, high = torch.where(too_flat, middle, low), torch.where(too_flat, high, middle)
    return torch.softmax(-distances * ((low + high) / 2).exp(), dim=1)


def affinities(x: Tensor, perplexity: float) -> Tensor:
    """Symmetric joint probabilities ``(n, n)`` of rows ``x (n, D)``: ``(P_cond + P_cond^T) / 2n``
    (:func:`conditional_affinities`), at least 1e-12 off the diagonal, 0 on it."""
    conditional = conditional_affinities(x, perplexity)
    return ((conditional + conditional.T) / (2 * len(x))).clamp_min(1e-12).fill_diagonal_(0.0)


def _student_t(y: Tensor) -> tuple[Tensor, Tensor]:
    """The Student-t (one degree of freedom) kernel ``(n, n)`` of ``y``'s rows, 0 on the diagonal, and ``Q``,
    the kernel normalised over all pairs (at least 1e-12)."""
    kernel = 1.0 / (1.0 + torch.cdist(y, y).pow(2))
    kernel.fill_diagonal_(0.0)
    return kernel, (kernel / kernel.sum()).clamp_min(1e-12)


def kl_divergence(p: Tensor, y: Tensor) -> Tensor:
    """``KL(P || Q)`` of the joint probabilities ``p (n, n)`` and the Student-t ``Q`` of ``y (n, 2)``."""
    _, q = _student_t(y)
    return (p * (p.clamp_min(1e-12) / q).log()).sum()


def kl_gradient(p: Tensor, y: Tensor) -> Tensor:
    """The gradient ``(n, 2)`` of :func:`kl_divergence` at ``y``, in closed form."""
    squares = y.pow(2).sum(dim=1)
    # the kernel of _student_t in two (n, n) allocations instead of eight, |y_i - y_j|^2 by one product
    # (in double its cancellation is far below the kernel's precision): half the time of a step
    kernel = (squares[:, None] + squares[None, :]).addmm_(y, y.T, alpha=-2.0).clamp_min_(0.0)
    kernel.add_(1.0).reciprocal_().fill_diagonal_(0.0)
    weighted = (kernel / kernel.sum()).clamp_min_(1e-12).neg_().add_(p).mul_(kernel)  # (p - q) * kernel
    return 4.0 * (weighted.sum(dim=1, keepdim=True) * y - weighted @ y)


def tsne(x: Tensor, perplexity: float = 30.0, steps: int = 1000) -> Tensor:
    """A 2-D embedding ``(n, 2)`` of rows ``x (n, D)`` (deterministic: the start is PCA's)."""
    p = affinities(x, perplexity)
    centred = x.double() - x.double().mean(dim=0)
    u, s, _ = torch.linalg.svd(centred, full_matrices=False)
    y = u[:, :2] * s[:2]
    spread = y[:, 0].std(correction=0)
    y = y / spread * 1e-4 if spread > 0 else y  # a collapsed model's nodes: all at one point
    learning_rate = max(len(x) / EXAGGERATION / 4, 50.0)
    y = _descend(p * EXAGGERATION, y, EXAGGERATED_STEPS, 0.5, learning_rate)
    return _descend(p, y, steps - EXAGGERATED_STEPS, 0.8, learning_rate).float()


def _descend(p: Tensor, y: Tensor, steps: int, momentum: float, learning_rate: float) -> Tensor:
    """``steps`` steps of gradient descent on ``KL(p || Q(y))`` with momentum and per-coordinate gains (that
    grow while the gradient keeps its sign, shrink when it flips), both starting afresh."""
    update, gains = torch.zeros_like(y), torch.ones_like(y)
    for _ in range(steps):
        gradient = kl_gradient(p, y)
        steady = (update * gradient) < 0  # the gradient still points the way the last step went
        gains = torch.where(steady, gains + 0.2, gains * 0.8).clamp_min(0.01)
        update = momentum * update - learning_rate * gains * gradient
        y = y + update
    return y
