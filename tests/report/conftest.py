"""The report pages written from one tiny store (``tests/report/pages_store.py``), once per test module."""
import pytest

from tests.report.pages_store import build


@pytest.fixture(scope="module")
def reports(empty_store, tmp_path_factory):
    """``(first, second)``: two folders the same store's pages were written into."""
    return build(empty_store, tmp_path_factory.mktemp("store"))


@pytest.fixture(scope="module")
def report(empty_store, tmp_path_factory):
    """One folder the store's pages were written into."""
    (folder,) = build(empty_store, tmp_path_factory.mktemp("store"), copies=1)
    return folder
