"""Typed schemas of every config group: what each key holds and the range it must lie in.

``cg.config.validation.validate`` merges the composed config into ``Config`` (a wrong type or an unknown key
fails there, naming the key) and runs each ``check`` (a value out of range fails, naming key and value).
Groups whose options build different classes (``method.prepare``, ``model.net``, ``features.source``, ...)
keep those nodes as mappings; what a class needs from them is checked when it is built.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Dict, List, Optional

from omegaconf import MISSING

from cg.config.values import Target, expect, has_target, makeable, one_of, positive
from cg.evaluate.metrics import TIE_POLICIES
from cg.graph.spec import NEGATIVE_POLICIES, EdgeSpec


@dataclass
class PathsSchema:
    data_dir: str = MISSING
    cache_dir: str = MISSING
    features_dir: str = MISSING
    output_dir: str = MISSING

    def check(self) -> None:  # every run writes its job folder there; the caches are checked where written
        makeable("paths.output_dir", self.output_dir)


@dataclass
class TrackingSchema:
    uri: str = MISSING
    experiment: str = MISSING
    figures: bool = True

    def check(self) -> None:
        expect(bool(self.uri.strip()), "tracking.uri", self.uri, "an MLflow tracking URI")
        expect(bool(self.experiment.strip()), "tracking.experiment", self.experiment, "an experiment name")


@dataclass
class EvaluateSchema:
    ties: str = "expected"

    def check(self) -> None:
        one_of("evaluate.ties", self.ties, TIE_POLICIES)


GROUPS = ("paths", "tracking", "evaluate", "method", "encoder", "arch", "features", "protocol", "selection", "labels",
          "edges", "model", "loss", "sampling", "train", "inference", "extract")


def known_groups(key: str, groups: list[str]) -> None:
    unknown = [g for g in groups if g not in GROUPS]
    expect(not unknown, key, groups, f"config groups among {', '.join(GROUPS)}")


@dataclass
class MethodSchema:
    name: str = MISSING
    groups: List[str] = field(default_factory=list)  # the groups it reads: a run logs them, reports compare them
    prepare: Target = field(default_factory=dict)  # cfg -> the job a run executes
    adapter: Optional[Target] = None  # method=prototypes|wise|cache: the adapter fitted (cg.train.adapt)
    search: Optional[Dict[str, Any]] = None  # ... and the grid selection= chooses its settings from

    def check(self) -> None:
        known_groups("method.groups", self.groups)
        has_target("method.prepare", self.prepare)


@dataclass
class EncoderSchema:
    name: str = MISSING
    source: Target = field(default_factory=dict)

    def check(self) -> None:
        has_target("encoder.source", self.source)


@dataclass
class ArchSchema:
    name: str = MISSING
    model: Optional[str] = MISSING  # null for the ensembles of the released text features
    pretrained: Optional[str] = None
    weights: Optional[str] = None  # a local state dict instead of the hub tag
    dim: int = MISSING
    released_text: Any = MISSING  # the stem of the released text-embedding files, or a list (an ensemble)
    combine: Optional[str] = None  # an ensemble's: concat (one feature) | mean (per-backbone fits averaged)

    def check(self) -> None:
        positive("arch.dim", self.dim)
        one_of("arch.combine", self.combine, (None, "concat", "mean"))
        if self.weights is not None:
            expect(Path(self.weights).is_file(), "arch.weights", self.weights, "an existing weights file")


@dataclass
class FeaturesSchema:
    source: Target = field(default_factory=dict)
    groups: List[str] = field(default_factory=list)  # the groups the source reads besides its own

    def check(self) -> None:
        known_groups("features.groups", self.groups)
        has_target("features.source", self.source)


@dataclass
class ProtocolSchema:
    split: Target = field(default_factory=dict)  # its class checks its own fields when it is built

    def check(self) -> None:
        has_target("protocol.split", self.split)


@dataclass
class SelectionSchema:
    _target_: str = MISSING  # cg.train.selection: ValSelection | CrossValidation | CategoryCrossValidation
    folds: Optional[int] = None
    seed: Optional[int] = None

    def check(self) -> None:
        if self.folds is not None:
            expect(self.folds >= 2, "selection.folds", self.folds, ">= 2")


@dataclass
class LabelsSchema:
    _target_: str = MISSING  # cg.train.labels: ReleasedLabels | HousekeepTop | HousekeepSoft | MixedLabels
    min_agreement: Optional[float] = None
    housekeep_weight: Optional[float] = None

    def check(self) -> None:
        if self.housekeep_weight is not None:
            expect(0 <= self.housekeep_weight <= 1, "labels.housekeep_weight", self.housekeep_weight,
                   "a fraction in [0, 1]")
        if self.min_agreement is not None:
            expect(0 < self.min_agreement <= 1, "labels.min_agreement", self.min_agreement, "null or a fraction in (0, 1]")


@dataclass
class EdgesSchema:
    spec: EdgeSpec = field(default_factory=EdgeSpec)
    negative_weights: str = "clamp"
    add_self_loops: bool = False
    min_agreement: Optional[float] = None

    def check(self) -> None:
        one_of("edges.negative_weights", self.negative_weights, NEGATIVE_POLICIES)
        if self.min_agreement is not None:
            expect(0 < self.min_agreement <= 1, "edges.min_agreement", self.min_agreement, "a fraction in (0, 1]")


MODEL_INITS = (None, "released")


@dataclass
class ModelSchema:
    init: Optional[str] = None  # "released": start from the released model2.pth
    net: Target = field(default_factory=dict)

    def check(self) -> None:
        one_of("model.init", self.init, MODEL_INITS)
        has_target("model.net", self.net)


@dataclass
class LossSchema:
    temperature: float = 0.1
    margin: float = 0.2
    fn: Target = field(default_factory=dict)

    def check(self) -> None:
        positive("loss.temperature", self.temperature)
        expect(math.isfinite(self.margin), "loss.margin", self.margin, "a finite number")
        has_target("loss.fn", self.fn)


@dataclass
class SamplingSchema:
    _target_: str = MISSING
    _partial_: bool = True
    k: int = 10
    batch_size: int = 64
    pool: Optional[int] = None  # hard negatives: the random pool the K most similar are taken from

    def check(self) -> None:
        positive("sampling.k", self.k)
        positive("sampling.batch_size", self.batch_size)
        if self.pool is not None:
            expect(self.pool >= self.k, "sampling.pool", self.pool, f">= sampling.k={self.k}")


# what train.precision accepts; cg.train.precision maps each to its torch dtype (here: no torch to import)
TRAIN_PRECISIONS = ("fp32", "bf16")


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

    def check(self) -> None:
        for name in ("epochs", "lr", "eval_every", "patience"):
            positive(f"train.{name}", getattr(self, name))
        one_of("train.precision", self.precision, TRAIN_PRECISIONS)
        expect(math.isfinite(self.weight_decay) and self.weight_decay >= 0, "train.weight_decay",
               self.weight_decay, "a finite value >= 0")


@dataclass
class InferenceSchema:
    query: str = "nodes"
    rooms: str = "graph"

    def check(self) -> None:
        one_of("inference.query", self.query, ("nodes", "text"))
        one_of("inference.rooms", self.rooms, ("graph", "alone"))


@dataclass
class ExtractSchema:
    """Types only: extraction checks what its values mean (``cg.features.extract``) before it reads an image."""

    batch_size: int = 64
    workers: int = 4
    device: str = "auto"
    precision: str = "auto"
    image_size: Optional[int] = None
    max_pixels: Optional[int] = None
    mapping: Optional[str] = None
    objects: Any = "data"
    rooms: Any = "data"
    store: Optional[str] = None
    cache_dir: str = MISSING
    room_templates: List[str] = field(default_factory=list)
    object_templates: List[str] = field(default_factory=list)


@dataclass
class Config:
    """The whole composed config (``conf/config.yaml``), ``hydra`` node excluded."""

    seed: int = 0
    images: Optional[str] = None  # an IRONA-style image folder
    paths: PathsSchema = field(default_factory=PathsSchema)
    tracking: TrackingSchema = field(default_factory=TrackingSchema)
    evaluate: EvaluateSchema = field(default_factory=EvaluateSchema)
    method: MethodSchema = field(default_factory=MethodSchema)
    encoder: EncoderSchema = field(default_factory=EncoderSchema)
    arch: ArchSchema = field(default_factory=ArchSchema)
    features: FeaturesSchema = field(default_factory=FeaturesSchema)
    protocol: ProtocolSchema = field(default_factory=ProtocolSchema)
    selection: SelectionSchema = field(default_factory=SelectionSchema)
    labels: LabelsSchema = field(default_factory=LabelsSchema)
    edges: EdgesSchema = field(default_factory=EdgesSchema)
    model: ModelSchema = field(default_factory=ModelSchema)
    loss: LossSchema = field(default_factory=LossSchema)
    sampling: SamplingSchema = field(default_factory=SamplingSchema)
    train: TrainSchema = field(default_factory=TrainSchema)
    inference: InferenceSchema = field(default_factory=InferenceSchema)
    extract: ExtractSchema = field(default_factory=ExtractSchema)

    def check(self) -> None:
        for part in fields(self):
            getattr(getattr(self, part.name), "check", lambda: None)()
        expect(self.seed >= 0, "seed", self.seed, "an integer >= 0")
        if self.images is not None:
            expect(Path(self.images).is_dir(), "images", self.images, "an existing image folder")
        if self.extract.mapping is not None:
            expect(Path(self.extract.mapping).is_file(), "extract.mapping", self.extract.mapping, "an existing CSV file")
