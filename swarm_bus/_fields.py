"""One vocabulary of validated fields for the wire messages (swarm_bus._messages) and the
scenario file (swarm_bus._schema): msgspec Annotated types that carry their ranges (the
parameter Structs both of them hold are swarm_bus._params').

A bound on every float (``ge``/``le``) also rejects NaN and +-inf, since NaN fails every
comparison. A bool is never accepted for an int or a float; an int is accepted for a float.
"""

from typing import Annotated, Any, Union

import msgspec
from msgspec import Meta, UnsetType

from ._keys import CHUNK_PATTERN

MAX_COORD = 1e7  # far beyond any arena; a position past it is a corrupt message
MAX_DEGRADE = 1e6  # a degrade value (speed, range, strength...) above it is refused
MAX_SPEED = 1e6  # distance per tick a Command carries
MAX_TURN_RATE = 1e3  # radians per tick a Command carries
# Noise std at most 1/100 of the coordinate bound: a believed pose or a noisy offset
# 50 std away still stays on the wire.
MAX_NOISE = MAX_COORD / 100
# A scenario name becomes the run folder runs/<name>-<time> and the swarm id: no '/', and
# it cannot start with '-' (the swarm id would read as a command-line flag) or '.'.
NAME_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$"
# What a string field's pattern allows, in words (errors and the docs' tables say it so).
PATTERN_HELP = {
    CHUNK_PATTERN: "letters, digits, '_' and '-' only",
    NAME_PATTERN: "letters, digits, '_', '-' and '.', not starting with '-' or '.' (it names runs/<name>-<time>/ and the swarm id)",
}


def _meta(help: str, **kw: Any) -> Meta:
    return Meta(**kw, description=help) if help else Meta(**kw)


def number(lo: float = -MAX_COORD, hi: float = MAX_COORD, help: str = "") -> Any:
    """A finite float in [lo, hi] (the bounds are also what rejects NaN and inf)."""
    return Annotated[float, _meta(help, ge=lo, le=hi)]


def integer(lo: int = 0, hi: int = 2**62, help: str = "") -> Any:
    return Annotated[int, _meta(help, ge=lo, le=hi)]


def string(max_length: int = 4096, pattern: str | None = None, help: str = "", min_length: int = 0) -> Any:
    kw: dict[str, Any] = {"max_length": max_length}
    if pattern is not None:
        kw["pattern"] = pattern
    if min_length:
        kw["min_length"] = min_length
    return Annotated[str, _meta(help, **kw)]


def described(t: Any, help: str) -> Any:
    return Annotated[t, Meta(description=help)]


def list_of(item: Any, max_len: int = 100_000) -> Any:
    return Annotated[list[item], Meta(max_length=max_len)]


def dict_of(value: Any, max_len: int = 10_000) -> Any:
    return Annotated[dict[str, value], Meta(max_length=max_len)]


def point(dims: int = 2) -> Any:
    """[x, y] (or dims numbers), each finite and within +-MAX_COORD."""
    return Annotated[list[number()], Meta(min_length=dims, max_length=dims)]


def optional(t: Any) -> Any:
    """A field that may be left out (UNSET: the reader's default applies)."""
    return Union[t, UnsetType]


Probability = number(0.0, 1.0)
ID = string(64)  # a robot id, as every message carries it


class Table(msgspec.Struct, forbid_unknown_fields=True, kw_only=True):
    """A table of fields (a scenario table, a message's parameters): unknown keys are refused."""
