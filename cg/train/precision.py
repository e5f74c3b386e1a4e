"""``train.precision``: the dtype a training step's products run in, with float32 master weights.

``bf16`` runs the forward under CPU autocast to bfloat16, so every GEMM (torch's own, and the
harness's oneDNN linear and dense adjacency blocks, which follow autocast themselves) multiplies
bfloat16 operands on the CPU's matrix units (AMX / AVX512-BF16: ~7x float32 here) with float32
accumulation (a CPU without them emulates bfloat16, slower than float32: :func:`precision_note` says
so at a run's start). Parameters, their gradients, Adam's state and the loss stay float32 (autocast
casts a weight for each product; its gradient flows back through the cast), as do the sparse products
(torch has no bfloat16 sparse product on CPU) and everything the products' outputs add into.
Validation and test run in float32 on the float32 graph.
"""
from __future__ import annotations

import copy
import dataclasses
from contextlib import AbstractContextManager
from typing import TYPE_CHECKING

import torch

from cg.config.schemas import TRAIN_PRECISIONS
from cg.graph.blocks import BlockAdjacency
from cg.model.gemm import bf16_gemm_native

if TYPE_CHECKING:
    from cg.graph.build import KnowledgeGraph

PRECISIONS = dict(zip(TRAIN_PRECISIONS, (torch.float32, torch.bfloat16), strict=True))


def autocast(precision: str, device: torch.device) -> AbstractContextManager:
    """The context a training step's forward runs in: autocast to ``precision``'s dtype, off for fp32."""
    dtype = PRECISIONS[precision]
    return torch.autocast(device.type, dtype=dtype, enabled=dtype != torch.float32)


def precision_note(precision: str) -> str | None:
    """What a user of ``precision`` for CPU training should know first: on a CPU without bfloat16
    instructions torch emulates the bfloat16 products (measured on a 2-core AVX2 EPYC: a conv1-shaped
    product ~5x slower than float32, a paper-scale epoch ~12x), so ``bf16`` is then slower, not faster;
    ``None`` otherwise."""
    if PRECISIONS[precision] != torch.bfloat16 or bf16_gemm_native():
        return None
    return (f"train.precision={precision}: this CPU ({torch.backends.cpu.get_cpu_capability()}) has no bfloat16 "
            "matrix instructions, so torch emulates them and training runs several times slower than fp32")


def lowered(graph: KnowledgeGraph, precision: str) -> KnowledgeGraph:
    """``graph`` with its constant GEMM operands (``adj_x``, ``adj_x_t`` and the adjacency's dense blocks)
    stored once in ``precision``'s dtype, so that no step casts them again; the same graph for fp32.

    ``x`` and the rest stay as they are: a residual network adds ``x`` to its output, and validation
    reads the float32 graph."""
    dtype = PRECISIONS[precision]
    if dtype == torch.float32:
        return graph
    data = copy.copy(graph.data)  # shallow: the float32 tensors are shared, not copied
    data.adj_x, data.adj_x_t = data.adj_x.to(dtype), data.adj_x_t.to(dtype)
    if isinstance(data.adj, BlockAdjacency):
        data.adj = data.adj.to(dtype)
    return dataclasses.replace(graph, data=data)
