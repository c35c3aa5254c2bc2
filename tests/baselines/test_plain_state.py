"""Plain-data state: what encodes comes back equal, and nothing else is built on reading."""

from __future__ import annotations

from collections import OrderedDict, deque

import numpy as np
import pytest

from baselines.plain_state import (
    Unsupported,
    decode,
    encode,
    object_state,
    restore_object,
)


def roundtrip(value):
    arrays: dict = {}
    return decode(encode(value, arrays, "v"), arrays)


def test_plain_values_come_back_equal_and_of_their_type():
    value = {"a": [1, 2.5, None, True, "s"], None: (3, float("nan"), float("-inf")),
             "q": deque([1, 2], maxlen=5), "o": OrderedDict([(None, np.arange(3))]),
             "n": np.float32(1.5), "b": np.array([True, False])}
    back = roundtrip(value)
    assert back["a"] == value["a"]
    assert back[None][0] == 3 and np.isnan(back[None][1]) and back[None][2] == float("-inf")
    assert isinstance(back[None], tuple)
    assert isinstance(back["q"], deque) and back["q"].maxlen == 5 and list(back["q"]) == [1, 2]
    assert isinstance(back["o"], OrderedDict) and np.array_equal(back["o"][None], np.arange(3))
    assert isinstance(back["n"], np.float32) and back["n"] == np.float32(1.5)
    assert back["b"].dtype == bool


def test_a_generator_continues_its_stream():
    rng = np.random.default_rng(7)
    rng.integers(10, size=3)
    copy = roundtrip(rng)
    assert np.array_equal(copy.integers(1000, size=5), rng.integers(1000, size=5))


@pytest.mark.parametrize("value", [object(), np.array([object()]), np.array(["text"]),
                                   (lambda: 0), {"k": object()}])
def test_values_without_a_plain_form_are_unsupported(value):
    with pytest.raises(Unsupported):
        encode(value, {}, "v")


@pytest.mark.parametrize("tree", [
    {"__pickle__": "x"}, {"__float__": "1e9"}, {"__generator__": {"__dict__": []}},
    {"__generator__": {"__dict__": [["bit_generator", "os.system"]], "ordered": False}},
    {"__array__": "v", "scalar": False, "extra": 1},
])
def test_anything_encode_cannot_have_made_is_refused(tree):
    with pytest.raises((ValueError, KeyError)):
        decode(tree, {})


class Thing:
    def __init__(self) -> None:
        self.counter = 0
        self.config = object()  # not plain: left to the freshly built object

    def step(self) -> None:
        self.counter += 1


def test_object_state_keeps_plain_attributes_and_restores_them():
    thing = Thing()
    thing.step()
    arrays: dict = {}
    state = object_state(thing, arrays, "t")
    assert set(state["attributes"]) == {"counter"}
    fresh = Thing()
    restore_object(fresh, state, arrays)
    assert fresh.counter == 1


class Other:
    pass


def test_restore_refuses_another_class_or_hiding_a_method():
    state = object_state(Thing(), {}, "t")
    with pytest.raises(ValueError, match="restored on"):
        restore_object(Other(), state, {})
    state["attributes"]["step"] = 1
    with pytest.raises(ValueError, match="step"):
        restore_object(Thing(), state, {})
