"""The edge options of ``conf/edges`` (the ``EdgeSpec`` a config's ``edges.spec`` fills), apart from the
torch code that builds the edges (``cg.graph.edges``): the config's schema checks them without importing torch."""
from __future__ import annotations

from dataclasses import dataclass, field

from cg.errors import ConfigError

SAME_ROOM_MODES = ("uniform_random", "constant")
NEGATIVE_POLICIES = ("clamp", "abs", "drop", "error")


@dataclass
class SelfEdges:
    """Type 1 options."""

    enabled: bool = True
    weight: float = 1.0


@dataclass
class SameObjectEdges:
    """Type 2 options."""

    enabled: bool = True
    weight: float = 1.0


@dataclass
class SameRoomEdges:
    """Type 3 options: ``mode`` "uniform_random" draws U(low, high) per pair, "constant" uses ``value``."""

    enabled: bool = True
    mode: str = "uniform_random"
    low: float = 0.5
    high: float = 0.7
    value: float = 0.6

    def __post_init__(self) -> None:
        key = "edges.spec.same_room"
        if self.mode not in SAME_ROOM_MODES:
            raise ConfigError(f"{key}.mode={self.mode!r}: expected one of {', '.join(SAME_ROOM_MODES)}")
        if self.low > self.high:
            raise ConfigError(f"{key}.low={self.low}: expected <= {key}.high={self.high}")


@dataclass
class CorrectRoomEdges:
    """Type 4 options: ``binary`` replaces the positive soft score by 1."""

    enabled: bool = True
    binary: bool = False


@dataclass
class WrongRoomEdges:
    """Type 5 options: ``binary`` replaces minus the negative soft score by -1."""

    enabled: bool = True
    binary: bool = False


@dataclass
class EdgeSpec:
    """All edge options; nested so a Hydra structured config can fill it."""

    self_edges: SelfEdges = field(default_factory=SelfEdges)
    same_object: SameObjectEdges = field(default_factory=SameObjectEdges)
    same_room: SameRoomEdges = field(default_factory=SameRoomEdges)
    correct_room: CorrectRoomEdges = field(default_factory=CorrectRoomEdges)
    wrong_room: WrongRoomEdges = field(default_factory=WrongRoomEdges)
