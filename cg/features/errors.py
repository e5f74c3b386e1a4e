"""The one exception type of :mod:`cg.features`."""
from __future__ import annotations

from cg.errors import UserError


class FeatureError(UserError):
    """Bad input or an unusable resource; the message names the file/field/value and what was expected."""
