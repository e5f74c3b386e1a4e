"""The one exception type of ``cg.data``."""
from __future__ import annotations

REFETCH_HINT = "refetch with `python -m cg.data fetch [--source DIR|URL]`"


class DataError(Exception):
    """A data file is missing, unreadable, fails verification, or holds unexpected content.

    The message always names the file, says what was expected and what was found,
    and (where fetching can help) how to refetch.
    """
