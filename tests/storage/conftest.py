import pytest

from storage.datadir import DataDir


@pytest.fixture
def data(tmp_path, monkeypatch) -> DataDir:
    monkeypatch.delenv("SMIL_DATABASE_URL", raising=False)
    return DataDir(tmp_path / "data")
