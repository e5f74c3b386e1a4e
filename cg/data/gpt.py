"""GPT-3 room rankings from the CLIPGraphs release (``clipgraphs/gpt_pred.txt``)."""
from __future__ import annotations

from dataclasses import dataclass, field

from cg.data.fetch import require
from cg.data import loaders
from cg.data.loaders import normalise_name

GPT_FILE = "clipgraphs/gpt_pred.txt"


@dataclass(frozen=True)
class GptPredictions:
    """Repaired GPT-3 rankings.

    ``rankings``: object -> all rooms, best first (keys in ``objects()`` order;
    only the objects the file covers, 110 in the release).
    ``repairs``: one human-readable note per repair, in file order.
    """

    rankings: dict[str, list[str]]
    repairs: list[str] = field(default_factory=list)


def gpt3_predictions() -> GptPredictions:
    """The release's GPT-3 rankings, repaired by :func:`parse_gpt_rankings` against ``objects()``/``rooms()``."""
    text = require(GPT_FILE).read_text(encoding="utf-8")
    return parse_gpt_rankings(text, loaders.objects(), loaders.rooms())


def parse_gpt_rankings(text: str, objects: list[str], rooms: list[str]) -> GptPredictions:
    """Parse ``object: room, room, ...`` lines into full rankings of ``rooms``.

    Repair policy (each repair except skipping a blank line adds a note):

    * whitespace around names is stripped; object and room names are matched
      after normalisation (case, spaces vs underscores) and returned in the
      spelling of ``objects`` / ``rooms``;
    * a repeated room keeps its first (best) position only;
    * unknown room names and empty entries are dropped;
    * rooms never mentioned are appended at the end in ``rooms`` order, so they
      rank below every mentioned room and tie-break by ``rooms`` order;
    * a line whose object is not in ``objects`` is skipped;
    * a second line for the same object is skipped (the first is kept);
    * a line without ``:`` is skipped; blank lines are ignored.
    """
    object_names = {normalise_name(name): name for name in objects}
    room_names = {normalise_name(name): name for name in rooms}
    found: dict[str, list[str]] = {}
    repairs: list[str] = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        head, colon, tail = line.partition(":")
        name = object_names.get(normalise_name(head))
        if not colon:
            repairs.append(f"line {number}: no ':' in {line.strip()!r}; line skipped")
        elif name is None:
            repairs.append(f"line {number}: object {head.strip()!r} is not a known object; line skipped")
        elif name in found:
            repairs.append(f"line {number}: another line for {name!r}; kept the first, line skipped")
        else:
            found[name] = _repair_ranking(tail, room_names, rooms, f"line {number} ({name})", repairs)
    return GptPredictions({name: found[name] for name in objects if name in found}, repairs)


def _repair_ranking(
    tail: str, room_names: dict[str, str], rooms: list[str], where: str, repairs: list[str]
) -> list[str]:
    first_position: dict[str, int] = {}
    for position, raw in enumerate(tail.split(","), start=1):
        room = room_names.get(normalise_name(raw))
        if not raw.strip():
            repairs.append(f"{where}: empty entry at position {position} dropped")
        elif room is None:
            repairs.append(f"{where}: unknown room {raw.strip()!r} at position {position} dropped")
        elif room in first_position:
            repairs.append(
                f"{where}: repeated room {room!r} at position {position} dropped, kept position {first_position[room]}"
            )
        else:
            first_position[room] = position
    missing = [room for room in rooms if room not in first_position]
    if missing:
        repairs.append(f"{where}: rooms never ranked appended last, in rooms order: {', '.join(missing)}")
    return list(first_position) + missing
