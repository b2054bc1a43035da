import pytest

from sim.tasks import ENVIRONMENTS
from storage.datadir import DataDir
from storage.training_view import Selection, training_view
from tests.storage.helpers import TASKS, record
from trainer.config import make_config

SIZE = (32, 24)


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory) -> DataDir:
    """Two short synthetic episodes per task."""
    data = DataDir(tmp_path_factory.mktemp("trainer") / "data")
    for task in TASKS:
        for _ in range(2):
            record(data, n=24, task=task)
    return data


def view_of(data: DataDir):
    return training_view(data, Selection(), SIZE, ENVIRONMENTS, val_fraction=0.25)


@pytest.fixture(scope="session")
def tiny_view(tiny_data):
    """The tiny episodes' training view, at 32x24."""
    return view_of(tiny_data)


def tiny_config(variant="smil", **kw):
    base = dict(input_size=SIZE, batch_size=16, epochs=1)
    return make_config(variant, "cpu-quick", **{**base, **kw})
