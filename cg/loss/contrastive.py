"""Contrastive losses over (anchor, positive, K negatives) samples (paper Sec. III, "Loss Function").

Every loss takes embeddings ``anchor (B, D)``, ``positive (B, D)``,
``negatives (B, K, D)`` (any scale: similarities are cosine, so they are
normalised here) and ``pos_weight (B,)``, the anchor-positive edge weight
(optional for losses that ignore it, so every loss can be called the same way).
Hyper-parameters are required keyword arguments so a Hydra config
(``_target_`` + ``_partial_: true``) must state them. Each returns the scalar
mean over the B samples.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor


def _check_temperature(temperature: float) -> None:
    if not temperature > 0:
        raise ValueError(f"temperature must be > 0, got {temperature}")


def _check_shapes(anchor: Tensor, positive: Tensor, negatives: Tensor, pos_weight: Tensor | None) -> None:
    if anchor.dim() != 2 or positive.shape != anchor.shape:
        raise ValueError(f"anchor {tuple(anchor.shape)} and positive {tuple(positive.shape)} must both be (B, D)")
    b, d = anchor.shape
    if negatives.dim() != 3 or negatives.shape[0] != b or negatives.shape[2] != d:
        raise ValueError(f"negatives {tuple(negatives.shape)} must be (B, K, D) = ({b}, K, {d})")
    if negatives.shape[1] < 1:
        raise ValueError("need K >= 1 negatives per sample, got K = 0")
    if pos_weight is not None and pos_weight.shape != (b,):
        raise ValueError(f"pos_weight {tuple(pos_weight.shape)} must be (B,) = ({b},)")


def similarities(anchor: Tensor, positive: Tensor, negatives: Tensor) -> tuple[Tensor, Tensor]:
    """Cosine similarities: anchor-positive ``(B,)`` and anchor-negatives ``(B, K)``."""
    a = F.normalize(anchor, dim=-1)
    pos = (a * F.normalize(positive, dim=-1)).sum(-1)
    neg = torch.einsum("bd,bkd->bk", a, F.normalize(negatives, dim=-1))
    return pos, neg


def _edge_factor(pos_weight: Tensor | None, loss_name: str) -> Tensor:
    if pos_weight is None:
        raise ValueError(f"{loss_name} needs pos_weight (B,)")
    return torch.exp(-pos_weight)


def clipgraphs_loss(
    anchor: Tensor, positive: Tensor, negatives: Tensor, pos_weight: Tensor, *, temperature: float
) -> Tensor:
    """Paper Eq. 1: ``-exp(-w) * log(exp(s+/T) / sum_i exp(s-_i/T))``, mean over B.

    The denominator holds the K negatives only (not the positive), so a sample
    can reach negative loss once s+ dominates. ``w`` = pos_weight ``(B,)``.
    """
    _check_temperature(temperature)
    _check_shapes(anchor, positive, negatives, pos_weight)
    pos, neg = similarities(anchor, positive, negatives)
    log_ratio = pos / temperature - torch.logsumexp(neg / temperature, dim=1)
    return (-_edge_factor(pos_weight, "clipgraphs_loss") * log_ratio).mean()


def infonce_loss(
    anchor: Tensor,
    positive: Tensor,
    negatives: Tensor,
    pos_weight: Tensor | None = None,
    *,
    temperature: float,
    weighted: bool = False,
) -> Tensor:
    """InfoNCE: ``-log(exp(s+/T) / (exp(s+/T) + sum_i exp(s-_i/T)))``, mean over B.

    With ``weighted`` each sample is scaled by ``exp(-pos_weight)`` as in Eq. 1
    (pos_weight then required).
    """
    _check_temperature(temperature)
    _check_shapes(anchor, positive, negatives, pos_weight)
    pos, neg = similarities(anchor, positive, negatives)
    logits = torch.cat([pos[:, None], neg], dim=1) / temperature
    loss = torch.logsumexp(logits, dim=1) - logits[:, 0]
    if weighted:
        loss = _edge_factor(pos_weight, "infonce_loss(weighted=True)") * loss
    return loss.mean()


def triplet_loss(
    anchor: Tensor, positive: Tensor, negatives: Tensor, pos_weight: Tensor | None = None, *, margin: float
) -> Tensor:
    """Triplet loss with cosine similarity: mean over K of ``relu(margin - s+ + s-_i)``, mean over B.

    FaceNet's distance form ``relu(d+ - d- + margin)`` with ``d = 1 - cos``.
    pos_weight is ignored.
    """
    _check_shapes(anchor, positive, negatives, pos_weight)
    pos, neg = similarities(anchor, positive, negatives)
    return F.relu(margin - pos[:, None] + neg).mean()


def margin_loss(
    anchor: Tensor, positive: Tensor, negatives: Tensor, pos_weight: Tensor | None = None, *, margin: float
) -> Tensor:
    """Contrastive margin loss: ``(1 - s+) + mean_i relu(s-_i - margin)``, mean over B (cosine s).

    Pulls the positive to similarity 1; pushes negatives only while above
    ``margin``. pos_weight is ignored.
    """
    _check_shapes(anchor, positive, negatives, pos_weight)
    pos, neg = similarities(anchor, positive, negatives)
    return ((1 - pos) + F.relu(neg - margin).mean(dim=1)).mean()


def npair_loss(
    anchor: Tensor,
    positive: Tensor,
    negatives: Tensor,
    pos_weight: Tensor | None = None,
    *,
    temperature: float,
    normalize: bool = True,
) -> Tensor:
    """Multi-class N-pair loss (Sohn 2016): ``log(1 + sum_i exp(s-_i - s+))``, mean over B.

    ``s`` = dot product of L2-normalised embeddings / T (with ``normalize``;
    then this equals unweighted :func:`infonce_loss` at the same T), or of the
    raw embeddings / T as in Sohn's original (``normalize=False``).
    pos_weight is ignored.
    """
    _check_temperature(temperature)
    _check_shapes(anchor, positive, negatives, pos_weight)
    if normalize:
        pos, neg = similarities(anchor, positive, negatives)
    else:
        pos = (anchor * positive).sum(-1)
        neg = torch.einsum("bd,bkd->bk", anchor, negatives)
    # log(1 + exp(x)) with x = logsumexp(s- - s+), both stable
    return F.softplus(torch.logsumexp((neg - pos[:, None]) / temperature, dim=1)).mean()
