"""A table of room prototypes that starts at the CLIP room text embeddings (anchored prototypes, WiSE-FT).

The table ``W (R, d)`` scores a query ``x (d,)`` by ``x W^T / T (+ b)``; it starts at the room embeddings
``W0`` (zero-shot CLIP) and is trained with cross-entropy over the rooms on the training objects, plus
``pull * ||W - W0||^2`` (anchored prototypes). WiSE-FT trains with ``pull = 0`` and interpolates the
weights, ``W0 + alpha (W - W0)``.

Many problems (folds x candidate settings) are fitted at once: ``weights (P, n)`` says which of the ``n``
training rows each problem fits (and how much), ``temperature``/``pull`` ``(P,)`` its settings. The
cross-entropy's gradient lies in the row space of the training features and the pull's in ``W - W0``,
so ``W - W0`` never leaves that space: it is fitted as ``delta (P, R, m)`` in an orthonormal basis
``(d, m)`` of it (``m <= n``). The optimiser is rotation invariant (Adam whose second moment is the
squared norm of each problem's whole gradient, :func:`norm_adam`), so this is exactly the fit of the full
``R x d`` table, whatever the basis: in particular a problem's fit does not depend on the rows it gives
weight 0 (a fold's held-out objects), although they are in the basis.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import torch
import torch.nn.functional as F
from torch import Tensor


@dataclass(frozen=True)
class Table:
    """Fitted tables of P problems: ``W_p = W0 + delta_p basis^T``; scores ``x W_p^T / T_p + bias_p``.

    rooms ``(R, d)`` = W0; basis ``(d, m)`` orthonormal; delta ``(P, R, m)``; bias ``(P, R)``;
    temperature ``(P,)``.
    """

    rooms: Tensor
    basis: Tensor
    delta: Tensor
    bias: Tensor
    temperature: Tensor

    def logits(self, x: Tensor) -> Tensor:
        """Scores ``(P, q, R)`` of queries ``x (q, d)`` (unit-normalised first, as the training rows)."""
        x = F.normalize(x.float(), dim=1)
        return _logits(_zero_shot(x, self.rooms), x @ self.basis, self.delta, self.bias, self.temperature)

    def interpolated(self, alpha: Tensor) -> Table:
        """WiSE-FT: the tables ``W0 + alpha_p (W_p - W0)`` (bias scaled alike) for ``alpha (P,)``."""
        return replace(self, delta=self.delta * alpha[:, None, None], bias=self.bias * alpha[:, None])


def span_basis(x: Tensor, tolerance: float = 1e-6) -> Tensor:
    """``(d, m)`` orthonormal basis of the row space of ``x (n, d)``: its right singular vectors whose
    singular value exceeds ``tolerance`` times the largest (``m <= min(n, d)``)."""
    _, s, vh = torch.linalg.svd(x.double(), full_matrices=False)
    return vh[s > s[0] * tolerance].T.float().contiguous()


def _zero_shot(x: Tensor, rooms: Tensor) -> Tensor:
    """``(q, R)`` cosines of unit rows ``x (q, d)`` with the room embeddings ``(R, d)``."""
    return x @ F.normalize(rooms.float(), dim=1).T


def _logits(zero_shot: Tensor, projected: Tensor, delta: Tensor, bias: Tensor, temperature: Tensor) -> Tensor:
    """``(P, q, R)``: ``(x W0^T + (x basis) delta^T) / T + bias`` from ``zero_shot = x W0^T (q, R)`` and
    ``projected = x basis (q, m)``."""
    moved = torch.matmul(projected, delta.transpose(1, 2))  # (P, q, R)
    return (zero_shot[None] + moved) / temperature[:, None, None] + bias[:, None, :]


def norm_adam(params: list[Tensor], grads: list[Tensor], state: list[tuple[Tensor, Tensor]], step: int, lr: float,
              betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-12) -> None:
    """One in-place step of Adam with one second moment per problem: each ``(P, ...)`` parameter moves by
    ``lr * m / sqrt(v)`` where ``m`` is the running mean of its gradient and ``v`` of the squared norm of
    problem p's gradient (bias-corrected). Rotation invariant within a problem; a step moves each problem's
    parameter by about ``lr`` in norm. ``state``: per parameter ``(m like param, v (P,))``, updated."""
    for param, grad, (m, v) in zip(params, grads, state):
        m.mul_(betas[0]).add_(grad, alpha=1 - betas[0])
        v.mul_(betas[1]).add_(grad.pow(2).flatten(1).sum(dim=1), alpha=1 - betas[1])
        m_hat, v_hat = m / (1 - betas[0] ** step), v / (1 - betas[1] ** step)
        shape = (-1,) + (1,) * (param.dim() - 1)
        param.sub_(lr * m_hat / (v_hat.sqrt().view(shape) + eps))


def _gradients(logits: Tensor, targets: Tensor, share: Tensor, projected: Tensor, delta: Tensor,
               temperature: Tensor, pull: Tensor) -> tuple[Tensor, Tensor]:
    """The gradients ``(delta (P, R, m), bias (P, R))`` of :func:`fit_table`'s loss, in closed form (autograd's
    graph of this small product cost more than the product): the cross-entropy's gradient on the logits
    ``(P, n, R)`` is ``share * (softmax * sum(targets) - targets)``; the logits are ``projected delta^T / T``
    plus what does not move."""
    on_logits = share[:, :, None] * (torch.softmax(logits, dim=2) * targets.sum(dim=1)[None, :, None] - targets[None])
    on_delta = torch.matmul(on_logits.transpose(1, 2), projected) / temperature[:, None, None]  # (P, R, m)
    return on_delta + 2 * pull[:, None, None] * delta, on_logits.sum(dim=1)


def fit_table(x: Tensor, targets: Tensor, rooms: Tensor, weights: Tensor, temperature: Tensor, pull: Tensor,
              steps: int, lr: float, bias: bool = False) -> Table:
    """Fit P anchored tables by full-batch :func:`norm_adam` from ``W = W0`` (``delta = 0``, ``bias = 0``).

    Args: x ``(n, d)`` training rows (unit-normalised here); targets ``(n, R)`` room distributions (one-hot
    or soft); rooms ``(R, d)`` = W0; weights ``(P, n)`` >= 0, each problem's weight of each row (0: not
    fitted; rows of a problem are averaged by it); temperature, pull ``(P,)``; ``steps`` steps of ``lr``
    (the norm of one step of a problem's table); ``bias``: also learn a free ``(R,)`` offset per problem
    (a room prior). Loss of problem p: ``sum_i w_pi CE_i / sum_i w_pi + pull_p ||delta_p||^2``
    (``= pull ||W - W0||^2``).
    """
    if weights.dim() != 2 or weights.shape[1] != len(x) or targets.shape != (len(x), len(rooms)):
        raise ValueError(f"x {tuple(x.shape)}, targets {tuple(targets.shape)}, weights {tuple(weights.shape)}: "
                         "expected (n, d), (n, R), (P, n)")
    x = F.normalize(x.float(), dim=1)
    basis = span_basis(x)
    problems = len(weights)
    delta = torch.zeros(problems, len(rooms), basis.shape[1])
    offset = torch.zeros(problems, len(rooms))
    params = [delta, offset] if bias else [delta]
    state = [(torch.zeros_like(p), torch.zeros(problems)) for p in params]
    share = weights / weights.sum(dim=1, keepdim=True).clamp_min(1e-12)  # (P, n)
    temperature, pull, targets = temperature.float(), pull.float(), targets.float()
    zero_shot, projected = _zero_shot(x, rooms), x @ basis  # constant through the fit
    for step in range(1, steps + 1):
        grads = _gradients(_logits(zero_shot, projected, delta, offset, temperature), targets, share, projected,
                           delta, temperature, pull)
        norm_adam(params, list(grads[:len(params)]), state, step, lr)
    return Table(rooms.float(), basis, delta, offset, temperature)
