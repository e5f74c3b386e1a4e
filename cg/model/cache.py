"""A cache of the training objects mixed with zero-shot CLIP (Tip-Adapter, Zhang et al. 2022,
https://arxiv.org/abs/2111.03930), training-free: keys are the training rows, values their room labels.

A query's affinity to key ``k`` is ``exp(-beta (1 - cos(x, k)))`` (``beta``: sharpness); its scores are
its zero-shot logits plus ``alpha`` times the affinity-weighted sum of the keys' labels,
``cos(x, W0) / T + alpha A Y``. At ``alpha = 0`` this is zero-shot CLIP.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor


def cache_logits(queries: Tensor, keys: Tensor, values: Tensor, rooms: Tensor, weights: Tensor, alpha: Tensor,
                 beta: Tensor, temperature: Tensor) -> Tensor:
    """Scores ``(P, q, R)`` of ``queries (q, d)`` for P problems.

    keys ``(n, d)`` training rows; values ``(n, R)`` their room distributions; rooms ``(R, d)``; weights
    ``(P, n)`` >= 0, which keys each problem holds (0: not in its cache); alpha, beta, temperature ``(P,)``.
    """
    if keys.shape[0] != values.shape[0] or weights.shape[1] != keys.shape[0]:
        raise ValueError(f"keys {tuple(keys.shape)}, values {tuple(values.shape)}, weights {tuple(weights.shape)}: "
                         "expected (n, d), (n, R), (P, n)")
    q = F.normalize(queries.float(), dim=1)
    similarity = q @ F.normalize(keys.float(), dim=1).T  # (q, n)
    zero_shot = q @ F.normalize(rooms.float(), dim=1).T  # (q, R)
    affinity = torch.exp(-beta[:, None, None] * (1 - similarity[None])) * weights[:, None, :]  # (P, q, n)
    cached = affinity @ values.float()  # (P, q, R)
    return zero_shot[None] / temperature[:, None, None] + alpha[:, None, None] * cached
