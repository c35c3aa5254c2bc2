"""Objects' state as plain data: a JSON tree plus named numpy arrays, read back without pickle.

`encode` turns None, bools, ints, floats, strings, lists, tuples, deques, dicts (order and
any plain keys kept), numpy arrays and scalars and numpy Generators into JSON (arrays go into
`arrays` under a key derived from their place in the tree); anything else raises
`Unsupported`. `object_state` keeps an object's attributes that encode and leaves out the rest
(spaces, configs, torch modules: what a fresh object built from the run's settings already
holds). Decoding builds only these types, so a damaged or hostile file can give wrong numbers
but never runs code.
"""

from __future__ import annotations

import inspect
import math
from collections import OrderedDict, deque
from collections.abc import Iterable
from typing import Any

import numpy as np

ArrayStore = dict[str, np.ndarray]


class Unsupported(TypeError):
    """A value that has no plain-data form."""


def encode(value: Any, arrays: ArrayStore, key: str) -> Any:
    """`value` as JSON, its arrays stored in `arrays` under keys starting with `key`."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, int) and not isinstance(value, np.integer):
        return value
    if isinstance(value, float) and not isinstance(value, np.floating):
        return value if math.isfinite(value) else {"__float__": repr(value)}
    if isinstance(value, (np.ndarray, np.generic)):
        array = np.asarray(value)
        if array.dtype.hasobject or array.dtype.kind not in "biufc":
            raise Unsupported(f"{key}: array of dtype {array.dtype}")
        arrays[key] = array
        return {"__array__": key, "scalar": isinstance(value, np.generic)}
    if isinstance(value, np.random.Generator):
        return {"__generator__": encode(value.bit_generator.state, arrays, key)}
    if isinstance(value, deque):
        return {"__deque__": _encode_items(value, arrays, key), "maxlen": value.maxlen}
    if isinstance(value, tuple) and type(value) is tuple:
        return {"__tuple__": _encode_items(value, arrays, key)}
    if isinstance(value, list) and type(value) is list:
        return _encode_items(value, arrays, key)
    if isinstance(value, dict):
        pairs = [[encode(k, arrays, f"{key}.k{i}"), encode(v, arrays, f"{key}.v{i}")]
                 for i, (k, v) in enumerate(value.items())]
        return {"__dict__": pairs, "ordered": isinstance(value, OrderedDict)}
    raise Unsupported(f"{key}: {type(value).__name__}")


def _encode_items(items: Iterable[Any], arrays: ArrayStore, key: str) -> list[Any]:
    return [encode(item, arrays, f"{key}.{i}") for i, item in enumerate(items)]


def decode(tree: Any, arrays: ArrayStore) -> Any:
    """The value `encode` made `tree` from; ValueError for anything it cannot have made."""
    if tree is None or isinstance(tree, (bool, int, float, str)):
        return tree
    if isinstance(tree, list):
        return [decode(item, arrays) for item in tree]
    if not isinstance(tree, dict) or len(tree) not in (1, 2):
        raise ValueError(f"not plain state: {str(tree)[:60]}")
    if "__float__" in tree:
        text = tree["__float__"]
        if text not in ("nan", "inf", "-inf"):
            raise ValueError(f"not a float: {text!r}")
        return float(text)
    if "__array__" in tree:
        array = arrays[str(tree["__array__"])]
        return array[()] if tree.get("scalar") else array
    if "__generator__" in tree:
        state = decode(tree["__generator__"], arrays)
        name = state.get("bit_generator") if isinstance(state, dict) else None
        if name not in ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64"):
            raise ValueError(f"not a numpy bit generator: {name!r}")
        bits = getattr(np.random, name)()
        bits.state = state
        return np.random.Generator(bits)
    if "__deque__" in tree:
        return deque(decode(tree["__deque__"], arrays), maxlen=tree.get("maxlen"))
    if "__tuple__" in tree:
        return tuple(decode(tree["__tuple__"], arrays))
    if "__dict__" in tree:
        pairs = [(decode(k, arrays), decode(v, arrays)) for k, v in tree["__dict__"]]
        return OrderedDict(pairs) if tree.get("ordered") else dict(pairs)
    raise ValueError(f"not plain state: {str(tree)[:60]}")


def object_state(obj: object, arrays: ArrayStore, key: str,
                 exclude: Iterable[str] = ()) -> dict[str, Any]:
    """The attributes of `obj` (but `exclude`) that have a plain form, encoded."""
    skip = set(exclude)
    state: dict[str, Any] = {"class": type(obj).__name__, "attributes": {}}
    for name, value in vars(obj).items():
        if name in skip:
            continue
        try:
            state["attributes"][name] = encode(value, arrays, f"{key}.{name}")
        except Unsupported:
            continue
    return state


def _is_behaviour(cls: type, name: str) -> bool:
    """Whether `name` on `cls` is a method, property or other descriptor (not a data default)."""
    found = inspect.getattr_static(cls, name, None)
    return callable(found) or hasattr(found, "__get__")


def restore_object(obj: object, state: dict[str, Any], arrays: ArrayStore) -> None:
    """Set the attributes `object_state` saved on `obj`, a freshly built object of the same
    class; ValueError if the class differs or a name would hide a method or property of the
    class (an instance attribute set only once it ran, such as a vec env's last actions, is
    allowed)."""
    if state.get("class") != type(obj).__name__:
        raise ValueError(f"state of a {state.get('class')}, restored on a {type(obj).__name__}")
    attributes = vars(obj)
    for name, tree in state["attributes"].items():
        if not str(name).isidentifier() or _is_behaviour(type(obj), name):
            raise ValueError(f"{type(obj).__name__} has no instance attribute {name!r}")
        attributes[name] = decode(tree, arrays)
