"""The world's state as versioned msgpack: what a checkpoint stores, without pickle.

A checkpoint file is the world's own, in its own run folder; still, a file is input, and a
pickle runs whatever code it names. This codec only builds plain data, numpy arrays and
the few classes of the world's state (``CLASSES``, by name), whose fields it sets
directly: no code from the file runs. Anything else is a clear error on both sides.

msgpack extension types (the payload of each is itself msgpack):
  1 ndarray [dtype, shape, bytes]  2 int beyond 64 bits (decimal text)  3 tuple [items]
  4 complex [re, im]  5 object [class name, fields]  6 numpy Generator [bit generator state]
  7 numpy scalar [dtype, bytes]  8 wire message (swarm_bus codec bytes)
  9 map of wire messages (``MessageMap``: one msgpack map, each value a message's swarm_bus bytes)
"""

from __future__ import annotations

from typing import Any

import threading

import msgpack
import msgspec
import numpy as np

import swarm_bus

STATE_VERSION = 2
_lock = threading.RLock()
_ARRAY, _BIGINT, _TUPLE, _COMPLEX, _OBJECT, _GENERATOR, _SCALAR, _MESSAGE, _MESSAGE_MAP = range(1, 10)


class StateError(ValueError):
    """State that this codec does not write or read (says what)."""


_CLASSES: dict[str, type] = {}


def _classes() -> dict[str, type]:
    if not _CLASSES:  # imported late: those modules import this one
        from ._boxpush import BoxPushCore, BoxRobot
        from ._cmommt import BatchedCmommt, CmommtCore, CmommtParams, Readings, _HeadingChanges
        from ._rng import ChunkedDraws

        _CLASSES.update({c.__name__: c for c in (BatchedCmommt, CmommtCore, CmommtParams, Readings, ChunkedDraws,
                                                 _HeadingChanges, BoxPushCore, BoxRobot)})
    return _CLASSES


def _fields(obj: Any) -> dict:
    get = getattr(type(obj), "__getstate__", None)
    state = obj.__getstate__() if get is not None and get is not object.__getstate__ else None
    return dict(obj.__dict__ if not isinstance(state, dict) else state)


def _array(obj: np.ndarray) -> msgpack.ExtType:
    if obj.dtype.hasobject:
        raise StateError("an array of Python objects cannot be stored")
    a = np.ascontiguousarray(obj)
    return msgpack.ExtType(_ARRAY, _pack([a.dtype.str, list(a.shape), a.tobytes()]))


def _scalar(obj: np.generic) -> msgpack.ExtType:
    return msgpack.ExtType(_SCALAR, _pack([obj.dtype.str, obj.tobytes()]))


def _bigint(obj: int) -> msgpack.ExtType:  # beyond 64 bits (msgpack's own ints end there): a PCG64 state
    return msgpack.ExtType(_BIGINT, str(obj).encode())


def _tuple(obj: tuple) -> msgpack.ExtType:
    return msgpack.ExtType(_TUPLE, _pack(list(obj)))


def _complex(obj: complex) -> msgpack.ExtType:
    return msgpack.ExtType(_COMPLEX, _pack([obj.real, obj.imag]))


def _generator(obj: np.random.Generator) -> msgpack.ExtType:
    # several draw streams share one generator (the sensors' miss and noise draws): the
    # snapshot keeps that sharing, as the running world has it
    ref = _memo.setdefault(id(obj), (len(_memo), obj))[0]
    return msgpack.ExtType(_GENERATOR, _pack([ref, obj.bit_generator.state]))


def _message(obj: swarm_bus.Message) -> msgpack.ExtType:
    return msgpack.ExtType(_MESSAGE, swarm_bus.encode(obj))


class MessageMap(dict):
    """A map of names to wire messages stored with one encoder call (the world's last command
    per robot: one ext per message was 160 us of a 100-robot checkpoint). Read back as a dict."""


def _envelope_version(obj: Any) -> int:
    if isinstance(obj, int):  # a message's `v` not read from the wire (swarm_bus writes it as the version)
        return int(obj)
    raise TypeError(f"{type(obj).__name__} is not a plain wire value")


_map_encoder = msgspec.msgpack.Encoder(enc_hook=_envelope_version)


def _message_map(obj: MessageMap) -> msgpack.ExtType:
    if all(isinstance(k, str) and isinstance(m, swarm_bus.Message) for k, m in obj.items()):
        try:
            # each value the bytes swarm_bus.encode gives that message (msgpack nests as it is)
            return msgpack.ExtType(_MESSAGE_MAP, _map_encoder.encode(obj))
        except (TypeError, OverflowError, msgspec.EncodeError):
            pass
    return dict(obj)  # a plain map, each message its own ext (what it always was)


def _object(obj: Any) -> msgpack.ExtType:
    return msgpack.ExtType(_OBJECT, _pack([type(obj).__name__, _fields(obj)]))


def _encoder_for(cls: type):
    """How an object of class `cls` is stored (by class alone), or None: not storable."""
    for base, encoder in ((MessageMap, _message_map), (np.ndarray, _array), (np.generic, _scalar), (int, _bigint), (tuple, _tuple),
                          (complex, _complex), (np.random.Generator, _generator), (swarm_bus.Message, _message)):
        if issubclass(cls, base):
            return encoder
    return _object if _classes().get(cls.__name__) is cls else None


# class -> its encoder: a checkpoint at every tick stores the same few classes (measured: the
# isinstance chain and a new msgpack Packer per nested value were most of a 10-robot snapshot)
_ENCODERS: dict[type, Any] = {}


def _default(obj: Any) -> msgpack.ExtType:
    cls = type(obj)
    encoder = _ENCODERS.get(cls)
    if encoder is None:
        encoder = _encoder_for(cls)
        if encoder is None:
            raise StateError(f"a {cls.__module__}.{cls.__name__} is not part of the world's storable state")
        _ENCODERS[cls] = encoder
    return encoder(obj)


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
    if code == _MESSAGE_MAP:
        unpacker = msgpack.Unpacker(raw=False, strict_map_key=False)
        unpacker.feed(data)
        out = {}
        for _ in range(unpacker.read_map_header()):
            name = unpacker.unpack()
            start = unpacker.tell()
            unpacker.skip()
            out[name] = swarm_bus.decode(data[start:unpacker.tell()])
        return out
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


_packers: list[msgpack.Packer] = []  # one per nesting depth (a Packer is busy while its `default` runs)
_depth = 0


def _pack(value: Any) -> bytes:
    """msgpack.packb(value, default=_default, use_bin_type=True, strict_types=True), the same
    bytes, without building a Packer for every nested value."""
    global _depth
    if _depth == len(_packers):
        _packers.append(msgpack.Packer(default=_default, use_bin_type=True, strict_types=True))
    depth = _depth
    _depth += 1
    try:
        return _packers[depth].pack(value)
    except BaseException:
        _packers[depth] = msgpack.Packer(default=_default, use_bin_type=True, strict_types=True)  # a clean buffer
        raise
    finally:
        _depth = depth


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
