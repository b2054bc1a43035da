"""Files from elsewhere that are not usable episodes get a clear error naming them."""

import pytest
from mcap.writer import Writer

from storage.reader import EpisodeFileError, EpisodeReader
from tests.storage.helpers import record


def test_truncated_file(data, tmp_path):
    ep = record(data, n=20)
    raw = data.path_of(ep).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(EpisodeFileError, match=r"cut.mcap: truncated"):
        EpisodeReader(cut)


def test_empty_and_non_mcap_files(tmp_path):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(EpisodeFileError, match="empty.mcap: empty file"):
        EpisodeReader(empty)
    text = tmp_path / "notes.mcap"
    text.write_text("hello, this is not MCAP at all")
    with pytest.raises(EpisodeFileError, match="notes.mcap: not an MCAP file"):
        EpisodeReader(text)
    with pytest.raises(EpisodeFileError, match="cannot open"):
        EpisodeReader(tmp_path / "missing.mcap")


def test_missing_channels(tmp_path):
    path = tmp_path / "other.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        cid = w.register_channel("/camera/image", "json", 0)
        w.add_message(cid, 1, b"{}", 1)
        w.finish()
    with pytest.raises(EpisodeFileError, match="other.mcap: missing channels: /robot/pose"):
        EpisodeReader(path)
