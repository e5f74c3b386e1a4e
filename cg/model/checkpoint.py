"""Loading the released CLIPGraphs ``model2.pth`` into ``GCNEncoder``."""
from __future__ import annotations

import logging
import re

import torch

from cg.model.encoders import GCNEncoder

log = logging.getLogger(__name__)
UNUSED = ("fc1.", "bn4.", "fc2.", "bn5.")  # defined in the released model, never called in its forward


def released_to_encoder_names(state: dict[str, torch.Tensor]) -> tuple[dict[str, torch.Tensor], list[str]]:
    """Rename released keys (``conv1.lin.weight``, ``fc3.bias``) to ours (``convs.0.lin.weight``, ``head.bias``).

    Returns the renamed state and the released keys that were dropped as unused.
    """
    renamed, dropped = {}, []
    for key, value in state.items():
        if key.startswith(UNUSED):
            dropped.append(key)
            continue
        key = re.sub(r"^conv(\d+)\.", lambda m: f"convs.{int(m.group(1)) - 1}.", key)
        renamed[re.sub(r"^fc3\.", "head.", key)] = value
    return renamed, dropped


def load_released(model: GCNEncoder, state: dict[str, torch.Tensor]) -> GCNEncoder:
    """Load the released weights; every tensor the model uses must match by name and shape."""
    renamed, dropped = released_to_encoder_names(state)
    if dropped:
        log.info("released checkpoint: dropped %d never-used tensors: %s", len(dropped), ", ".join(dropped))
    expected = {k: tuple(v.shape) for k, v in model.state_dict().items()}
    found = {k: tuple(v.shape) for k, v in renamed.items()}
    if expected != found:
        missing = sorted(set(expected) - set(found))
        extra = sorted(set(found) - set(expected))
        shapes = sorted(k for k in set(expected) & set(found) if expected[k] != found[k])
        raise ValueError(
            f"released checkpoint does not fit the model: missing {missing}, unexpected {extra}, "
            f"shape mismatch {[(k, found[k], expected[k]) for k in shapes]}"
        )
    model.load_state_dict(renamed)
    return model
