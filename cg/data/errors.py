"""The one exception type of ``cg.data``, and the refetch advice its messages give."""
from __future__ import annotations

from cg.errors import UserError


def refetch_hint(large: bool = False) -> str:
    """How to refetch; large files are fetched only with ``--include-large``."""
    flag = " --include-large" if large else ""
    return f"refetch with `python -m cg.data fetch{flag} [--source DIR|URL]`"


class DataError(UserError):
    """A data file is missing, unreadable, fails verification, or holds unexpected content.

    The message always names the file, says what was expected and what was found,
    and (where fetching can help) how to refetch.
    """
