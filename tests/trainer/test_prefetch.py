"""The batch prefetcher: same items in the same order, errors reach the trainer, and a
training step that stops early leaves no worker behind."""

import threading

import pytest

from trainer.prefetch import prefetched


def test_items_come_out_in_order_made_ahead():
    made = []

    def make(i):
        made.append(i)
        return i * i

    assert list(prefetched(make, range(50), depth=3)) == [i * i for i in range(50)]
    assert made == list(range(50))


def test_an_error_in_the_worker_is_raised_in_the_consumer():
    def make(i):
        if i == 4:
            raise ValueError("bad batch 4")
        return i

    got = []
    with pytest.raises(ValueError, match="bad batch 4"):
        for v in prefetched(make, range(10)):
            got.append(v)
    assert got == [0, 1, 2, 3]


def test_stopping_early_ends_the_worker():
    before = threading.active_count()
    gen = prefetched(lambda i: i, iter(range(10_000)), depth=2)
    assert [next(gen) for _ in range(3)] == [0, 1, 2]
    gen.close()
    assert threading.active_count() == before
