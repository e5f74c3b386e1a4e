"""Typed schemas for the config groups where a typo or a bad value would hurt.

The YAML options of ``sampling``, ``loss``, ``train`` and ``edges`` extend these schemas (their
defaults list names ``base``), so Hydra itself rejects a wrong type or a misspelt key at composition;
``validate`` then checks ranges before any work starts.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from cg.graph.edges import NEGATIVE_POLICIES, EdgeSpec
from cg.train.precision import PRECISIONS


def _positive(name: str, value: float) -> None:
    if not value > 0:
        raise ValueError(f"{name}={value}: expected a value > 0")


@dataclass
class SamplingSchema:
    _target_: str = MISSING
    _partial_: bool = True
    k: int = 10
    batch_size: int = 64

    def __post_init__(self) -> None:
        _positive("sampling.k", self.k)
        _positive("sampling.batch_size", self.batch_size)


@dataclass
class HardNegativeSchema(SamplingSchema):
    pool: int = 50

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.pool < self.k:
            raise ValueError(f"sampling.pool={self.pool}: expected >= sampling.k={self.k}")


@dataclass
class LossSchema:
    temperature: float = 0.1
    margin: float = 0.2
    fn: Any = MISSING

    def __post_init__(self) -> None:
        _positive("loss.temperature", self.temperature)


@dataclass
class TrainSchema:
    epochs: int = 300
    lr: float = 1e-3
    weight_decay: float = 0.0
    eval_every: int = 5
    patience: int = 10
    progress: bool = True
    tsne: bool = True
    deterministic: bool = True
    precision: str = "fp32"

    def __post_init__(self) -> None:
        for name in ("epochs", "lr", "eval_every", "patience"):
            _positive(f"train.{name}", getattr(self, name))
        if self.precision not in PRECISIONS:
            raise ValueError(f"train.precision={self.precision!r}: expected one of {tuple(PRECISIONS)}")


@dataclass
class EdgesSchema:
    spec: EdgeSpec = field(default_factory=EdgeSpec)
    negative_weights: str = "clamp"
    add_self_loops: bool = False
    min_agreement: Optional[float] = None

    def __post_init__(self) -> None:
        if self.negative_weights not in NEGATIVE_POLICIES:
            raise ValueError(f"edges.negative_weights={self.negative_weights!r}: expected one of {NEGATIVE_POLICIES}")
        if self.min_agreement is not None and not 0 < self.min_agreement <= 1:
            raise ValueError(f"edges.min_agreement={self.min_agreement}: expected a fraction in (0, 1]")


SCHEMAS = {"sampling": SamplingSchema, "loss": LossSchema, "train": TrainSchema, "edges": EdgesSchema}


def register_schemas() -> None:
    """Make ``base`` available in each schema'd group (idempotent)."""
    store = ConfigStore.instance()
    for group, schema in SCHEMAS.items():
        store.store(group=group, name="base", node=schema)
    store.store(group="sampling", name="base_hard_negative", node=HardNegativeSchema)


def validate(cfg: DictConfig) -> None:
    """Range checks of the schema'd groups; raises ValueError naming the key, the value and what was expected."""
    for group in SCHEMAS:
        if group in cfg:
            OmegaConf.to_object(cfg[group])


register_schemas()
