"""The one exception type of :mod:`cg.features`."""
from __future__ import annotations


class FeatureError(Exception):
    """Bad input or an unusable resource; the message names the file/field/value and what was expected."""
