"""The world's state as versioned msgpack: what a checkpoint stores, without pickle.

A checkpoint file is the world's own, in its own run folder; still, a file is input, and a
pickle runs whatever code it names. This codec only builds plain data, numpy arrays and
the few classes of the world's state (``CLASSES``, by name), whose fields it sets
directly: no code from the file runs. Anything else is a clear error on both sides.

msgpack extension types (the payload of each is itself msgpack):
  1 ndarray [dtype, shape, bytes]  2 int beyond 64 bits (decimal text)  3 tuple [items]
  4 complex [re, im]  5 object [class name, fields]  6 numpy Generator [bit generator state]
  7 numpy scalar [dtype, bytes]  8 wire message (swarm_bus codec bytes)
"""

from __future__ import annotations

from typing import Any

import threading

import msgpack
import numpy as np

import swarm_bus

STATE_VERSION = 1
_lock = threading.RLock()
_ARRAY, _BIGINT, _TUPLE, _COMPLEX, _OBJECT, _GENERATOR, _SCALAR, _MESSAGE = range(1, 9)


class StateError(ValueError):
    """State that this codec does not write or read (says what)."""


def _classes() -> dict[str, type]:
    from ._boxpush import BoxPushCore, BoxRobot
    from ._cmommt import BatchedCmommt, CmommtCore, CmommtParams, Readings, _HeadingChanges
    from ._rng import ChunkedDraws

    return {c.__name__: c for c in (BatchedCmommt, CmommtCore, CmommtParams, Readings, ChunkedDraws, _HeadingChanges,
                                    BoxPushCore, BoxRobot)}


def _fields(obj: Any) -> dict:
    get = getattr(type(obj), "__getstate__", None)
    state = obj.__getstate__() if get is not None and get is not object.__getstate__ else None
    return dict(obj.__dict__ if not isinstance(state, dict) else state)


def _default(obj: Any) -> msgpack.ExtType:
    if isinstance(obj, np.ndarray):
        if obj.dtype.hasobject:
            raise StateError("an array of Python objects cannot be stored")
        a = np.ascontiguousarray(obj)
        return msgpack.ExtType(_ARRAY, _pack([a.dtype.str, list(a.shape), a.tobytes()]))
    if isinstance(obj, np.generic):
        return msgpack.ExtType(_SCALAR, _pack([obj.dtype.str, obj.tobytes()]))
    if isinstance(obj, int):  # beyond 64 bits (msgpack's own ints end there): a PCG64 state
        return msgpack.ExtType(_BIGINT, str(obj).encode())
    if isinstance(obj, tuple):
        return msgpack.ExtType(_TUPLE, _pack(list(obj)))
    if isinstance(obj, complex):
        return msgpack.ExtType(_COMPLEX, _pack([obj.real, obj.imag]))
    if isinstance(obj, np.random.Generator):
        # several draw streams share one generator (the sensors' miss and noise draws): the
        # snapshot keeps that sharing, as the running world has it
        ref = _memo.setdefault(id(obj), (len(_memo), obj))[0]
        return msgpack.ExtType(_GENERATOR, _pack([ref, obj.bit_generator.state]))
    if isinstance(obj, swarm_bus.Message):
        return msgpack.ExtType(_MESSAGE, swarm_bus.encode(obj))
    name = type(obj).__name__
    if _classes().get(name) is type(obj):
        return msgpack.ExtType(_OBJECT, _pack([name, _fields(obj)]))
    raise StateError(f"a {type(obj).__module__}.{name} is not part of the world's storable state")


def _ext_hook(code: int, data: bytes) -> Any:
    if code == _ARRAY:
        dtype, shape, raw = _unpack(data)
        dt = np.dtype(dtype)
        if dt.hasobject:
            raise StateError("an array of Python objects in a checkpoint")
        return np.frombuffer(raw, dtype=dt).reshape(shape).copy()
    if code == _SCALAR:
        dtype, raw = _unpack(data)
        return np.frombuffer(raw, dtype=np.dtype(dtype))[0]
    if code == _BIGINT:
        return int(data.decode())
    if code == _TUPLE:
        return tuple(_unpack(data))
    if code == _COMPLEX:
        re, im = _unpack(data)
        return complex(re, im)
    if code == _GENERATOR:
        ref, state = _unpack(data)
        if ref in _memo:
            return _memo[ref]
        bit_generator = getattr(np.random, str(state.get("bit_generator")), None)
        if bit_generator is None or not isinstance(bit_generator, type) or not issubclass(bit_generator, np.random.BitGenerator):
            raise StateError(f"unknown bit generator {state.get('bit_generator')!r}")
        bg = bit_generator()
        bg.state = state
        _memo[ref] = g = np.random.Generator(bg)
        return g
    if code == _MESSAGE:
        return swarm_bus.decode(data)
    if code == _OBJECT:
        name, fields = _unpack(data)
        cls = _classes().get(name)
        if cls is None:
            raise StateError(f"class {name!r} is not part of the world's state")
        obj = cls.__new__(cls)
        if cls.__dict__.get("__setstate__") or any("__setstate__" in c.__dict__ for c in cls.__mro__[1:-1]):
            obj.__setstate__(fields)
        else:
            obj.__dict__.update(fields)
        return obj
    raise StateError(f"unknown extension type {code}")


_memo: dict = {}  # shared objects of the snapshot being packed or unpacked (one at a time: _lock)


def _pack(value: Any) -> bytes:
    return msgpack.packb(value, default=_default, use_bin_type=True, strict_types=True)


def _unpack(data: bytes) -> Any:
    return msgpack.unpackb(data, ext_hook=_ext_hook, raw=False, strict_map_key=False)


def pack(value: Any) -> bytes:
    with _lock:
        _memo.clear()
        try:
            return _pack(value)
        finally:
            _memo.clear()


def unpack(data: bytes) -> Any:
    with _lock:
        _memo.clear()
        try:
            return _unpack(data)
        finally:
            _memo.clear()
