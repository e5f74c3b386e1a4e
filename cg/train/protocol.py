"""Which object nodes train, validate and test: the ``protocol=`` axis.

``UnseenObjects``: test objects never appear in training (Housekeep's object split, or k folds over
objects). ``SeenImages``: every object trains, on some of its images; others validate and test
(the paper's 15:5:10 split of each object's images).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from cg import data
from cg.errors import ConfigError
from cg.features.sources import NodeFeatures


@dataclass
class Split:
    """Node indices into ``NodeFeatures.x``: ``train`` enter the graph; ``val``/``test`` are queried alone."""

    train: torch.Tensor
    val: torch.Tensor
    test: torch.Tensor

    def sizes(self) -> dict[str, int]:
        return {name: len(getattr(self, name)) for name in ("train", "val", "test")}


def _check_seed(seed: object) -> None:
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ConfigError(f"protocol.split.seed={seed!r}: expected an integer >= 0")


def _nodes_of(features: NodeFeatures, objects: set[str]) -> torch.Tensor:
    wanted = torch.tensor([o in objects for o in features.objects])
    return torch.nonzero(wanted[features.node_object]).flatten()


@dataclass
class UnseenObjects:
    """Split by object: Housekeep's 110/27/132 split, or fold ``fold`` of ``folds`` (seeded) when folds is set."""

    folds: int | None = None
    fold: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        _check_seed(self.seed)
        if self.folds is None:
            if self.fold != 0:  # else a user asking for fold 3 would silently get Housekeep's split
                raise ConfigError(f"protocol.split.fold={self.fold!r}: needs protocol.split.folds (null: Housekeep's split)")
            return
        if not isinstance(self.folds, int) or self.folds < 3:  # a test fold, a val fold and one to train on
            raise ConfigError(f"protocol.split.folds={self.folds!r}: expected an integer >= 3 (or null)")
        if not isinstance(self.fold, int) or not 0 <= self.fold < self.folds:
            raise ConfigError(f"protocol.split.fold={self.fold!r}: expected 0 <= fold < folds={self.folds}")

    def __call__(self, features: NodeFeatures) -> Split:
        groups = self._object_groups(features.objects)
        split = Split(*(_nodes_of(features, groups[name]) for name in ("train", "val", "test")))
        empty = [name for name, n in split.sizes().items() if n == 0]
        if empty:
            raise ConfigError(f"protocol=unseen: no {empty} nodes among the {len(features.objects)} objects of the features")
        return split

    def _object_groups(self, objects: list[str]) -> dict[str, set[str]]:
        if self.folds is None:
            return {name: set(names) for name, names in data.housekeep_split().items()}
        if self.folds > len(objects):
            raise ConfigError(f"protocol.split.folds={self.folds}: expected at most one fold per object "
                              f"({len(objects)} objects)")
        order = torch.randperm(len(objects), generator=torch.Generator().manual_seed(self.seed))
        fold_of = torch.empty(len(objects), dtype=torch.long)
        fold_of[order] = torch.arange(len(objects)) % self.folds
        val_fold = (self.fold + 1) % self.folds
        pick = lambda f: {objects[i] for i in torch.nonzero(f).flatten().tolist()}
        return {"test": pick(fold_of == self.fold), "val": pick(fold_of == val_fold),
                "train": pick((fold_of != self.fold) & (fold_of != val_fold))}


@dataclass
class SeenImages:
    """Split each object's images train:val:test (15:5:10 by default), seeded; or follow the released split."""

    ratio: tuple[int, int, int] = (15, 5, 10)
    seed: int = 0
    use_released_split: bool = False

    def __post_init__(self) -> None:
        _check_seed(self.seed)
        if not isinstance(self.use_released_split, bool):
            raise ConfigError(f"protocol.split.use_released_split={self.use_released_split!r}: expected true or false")
        ratio = list(self.ratio)
        if len(ratio) != 3 or not all(isinstance(r, int) and r > 0 for r in ratio):
            raise ConfigError(f"protocol.split.ratio={ratio}: expected three positive integers train:val:test")

    def __call__(self, features: NodeFeatures) -> Split:
        if int(features.nodes_per_object.max()) < 3:
            raise ConfigError("protocol=seen splits each object's images, but the features have one node per "
                             "object: use features=images")
        if self.use_released_split:
            return self._released(features)
        generator = torch.Generator().manual_seed(self.seed)
        parts: list[list[torch.Tensor]] = [[], [], []]
        for obj in range(len(features.objects)):
            nodes = torch.nonzero(features.node_object == obj).flatten()
            nodes = nodes[torch.randperm(len(nodes), generator=generator)]
            for part, chunk in zip(parts, self._cut(nodes)):
                part.append(chunk)
        return Split(*(torch.cat(p).sort().values for p in parts))

    def _cut(self, nodes: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """Cut by the ratio, keeping at least one image per part when the object has three or more."""
        total = sum(self.ratio)
        n = len(nodes)
        n_val = max(1, round(n * self.ratio[1] / total)) if n >= 3 else 0
        n_test = max(1, round(n * self.ratio[2] / total)) if n >= 2 else 0
        n_train = n - n_val - n_test
        return nodes[:n_train], nodes[n_train:n_train + n_val], nodes[n_train + n_val:]

    def _released(self, features: NodeFeatures) -> Split:
        splits = features.node_split
        if any(s is None for s in splits):
            raise ConfigError("protocol.split.use_released_split=true needs a store whose images carry a split")
        pick = lambda name: torch.tensor([i for i, s in enumerate(splits) if s == name], dtype=torch.long)
        return Split(pick("train"), pick("val"), pick("test"))
