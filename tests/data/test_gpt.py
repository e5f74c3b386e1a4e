"""parse_gpt_rankings on malformed input, and the release file."""
from __future__ import annotations

from pathlib import Path

from cg.data import gpt3_predictions, parse_gpt_rankings, rooms

OBJECTS = ["apple", "book", "set-top_box"]
ROOMS = ["bathroom", "kitchen", "living_room", "home_office"]


def test_clean_line_is_untouched() -> None:
    parsed = parse_gpt_rankings("apple: kitchen, living_room, bathroom, home_office\n", OBJECTS, ROOMS)
    assert parsed.rankings == {"apple": ["kitchen", "living_room", "bathroom", "home_office"]}
    assert parsed.repairs == []


def test_repairs_are_applied_and_noted() -> None:
    text = "\n".join(
        [
            "book: Living Room , kitchen, living_room, attic, , home office",  # case/space, repeat, unknown, empty, missing
            "",
            "   ",
            "set-top box: kitchen",  # object spelled with a space; 3 rooms missing
            "no colon here",
            "flying_carpet: kitchen, bathroom",
            "book: bathroom, kitchen, living_room, home_office",
        ]
    )
    parsed = parse_gpt_rankings(text, OBJECTS, ROOMS)
    assert parsed.rankings == {
        "book": ["living_room", "kitchen", "home_office", "bathroom"],
        "set-top_box": ["kitchen", "bathroom", "living_room", "home_office"],
    }
    assert list(parsed.rankings) == ["book", "set-top_box"]  # objects order
    assert parsed.repairs == [
        "line 1 (book): repeated room 'living_room' at position 3 dropped, kept position 1",
        "line 1 (book): unknown room 'attic' at position 4 dropped",
        "line 1 (book): empty entry at position 5 dropped",
        "line 1 (book): rooms never ranked appended last, in rooms order: bathroom",
        "line 4 (set-top_box): rooms never ranked appended last, in rooms order: bathroom, living_room, home_office",
        "line 5: no ':' in 'no colon here'; line skipped",
        "line 6: object 'flying_carpet' is not a known object; line skipped",
        "line 7: another line for 'book'; kept the first, line skipped",
    ]


def test_every_ranking_is_a_permutation_of_rooms() -> None:
    parsed = parse_gpt_rankings("apple: kitchen, kitchen, kitchen\nbook:\n", OBJECTS, ROOMS)
    assert all(sorted(r) == sorted(ROOMS) for r in parsed.rankings.values())
    assert parsed.rankings["book"] == ROOMS


def test_release_file(data_env: Path) -> None:
    predictions = gpt3_predictions()
    assert len(predictions.rankings) == 110
    assert all(sorted(ranking) == sorted(rooms()) for ranking in predictions.rankings.values())
    assert predictions.rankings["butter_dish"][-1] == "utility_room"  # never ranked: appended last
    repaired = {note.split("(")[1].split(")")[0] for note in predictions.repairs}
    assert repaired == {"butter_dish", "cake_pan", "candle_holder", "candy", "dumbbell_rack"}
