import pytest

from sim.tasks import ENVIRONMENTS
from storage.datadir import DataDir
from storage.training_view import Selection, training_view
from tests.storage.helpers import TASKS, record
from trainer.config import make_config

SIZE = (32, 24)


@pytest.fixture(scope="session")
def tiny_view(tmp_path_factory):
    """Two short synthetic episodes per task, at 32x24."""
    data = DataDir(tmp_path_factory.mktemp("trainer") / "data")
    for task in TASKS:
        for _ in range(2):
            record(data, n=24, task=task)
    return training_view(data, Selection(), SIZE, ENVIRONMENTS, val_fraction=0.25)


def tiny_config(variant="smil", **kw):
    base = dict(input_size=SIZE, batch_size=16, epochs=1)
    return make_config(variant, "cpu-quick", **{**base, **kw})
