import pytest

from storage.datadir import DataDir


@pytest.fixture
def data(tmp_path, monkeypatch) -> DataDir:
    monkeypatch.delenv("SMIL_DATABASE_URL", raising=False)
    return DataDir(tmp_path / "data")


@pytest.fixture
def data_on_both(tmp_path, monkeypatch, catalog_url) -> DataDir:
    """A data folder whose catalog is on SQLite, then on PostgreSQL (tests/conftest.py)."""
    monkeypatch.setenv("SMIL_DATABASE_URL", catalog_url)
    return DataDir(tmp_path / "data")
