"""The parameter Structs of the wire and the scenario: the maps a message carries whose shape
depends on a kind (fault params, BarrierAck.applied, impairment rules, WorldControl params).

They stay plain maps on the message object (every user reads them as dicts), but
swarm_bus._messages.decode checks each against the Struct here with msgspec's validating
converter: unknown keys, wrong shapes and values out of range are a decode error.
DegradeParams and Burst are the scenario's too (swarm_bus._schema), the same fields and bounds.
"""

from typing import Annotated

import msgspec
from msgspec import UNSET, Meta, field

from ._fields import ID, MAX_DEGRADE, MAX_NOISE, MAX_SPEED, MAX_TURN_RATE, Probability, Table
from ._fields import integer, number, optional, string

class Burst(Table):
    """Gilbert-Elliott loss: an impairment rule's and a loss fault's `burst`."""

    p_enter: Probability
    p_exit: Probability
    loss_bad: Probability = 1.0
    loss_good: Probability = 0.0


class DegradeParams(Table):
    """A degrade fault's params and WorldControl(degrade).params: each within what a body can
    carry on the wire (a Command's speed and turn rate, the noise bound)."""

    max_speed: optional(number(0.0, min(MAX_SPEED, MAX_DEGRADE))) = UNSET
    max_turn_rate: optional(number(0.0, min(MAX_TURN_RATE, MAX_DEGRADE))) = UNSET
    push_strength: optional(number(0.0, MAX_DEGRADE)) = UNSET
    sensing_range: optional(number(0.0, MAX_DEGRADE)) = UNSET
    sensor_noise_range: optional(number(0.0, min(MAX_NOISE, MAX_DEGRADE))) = UNSET
    sensor_miss_probability: optional(Probability) = UNSET
    stuck: optional(bool) = UNSET


class _Typed(msgspec.Struct, forbid_unknown_fields=True, omit_defaults=True):
    pass


Ticks = number(0, 1e6)  # ticks in lockstep, seconds in realtime


class FaultParams(DegradeParams):
    """Fault.params / ProcessControl.params: every parameter of every fault kind (monitor/_faults.py
    checks which ones a kind takes)."""

    probability: optional(Probability) = UNSET
    burst: optional(Burst) = UNSET
    dst: optional(Annotated[list[ID], Meta(max_length=10_000)] | string(10_000)) = UNSET
    latency: optional(Ticks) = UNSET
    jitter: optional(Ticks) = UNSET
    groups: optional(Annotated[list[Annotated[list[ID], Meta(max_length=10_000)] | string(10_000)], Meta(max_length=1000)]) = UNSET
    oneway: optional(bool) = UNSET
    body: optional(string(64)) = UNSET
    controller: optional(string(256)) = UNSET
    policy: optional(string(1024)) = UNSET
    restart_after: optional(Ticks) = UNSET


class AppliedFault(_Typed):
    """One entry of BarrierAck.applied: a fault as the monitor applied it."""

    kind: string(32)
    target: string(256) = ""
    at: number(0) = 0.0
    duration: number(0) = 0.0
    tick: integer() = 0
    ident: integer() = 0
    params: FaultParams = field(default_factory=FaultParams)
    undoes: integer() | None = None
    late: bool = False
    request: integer() | None = None
    wall_time: number(0, 1e12) | None = None  # unix seconds
    result: string(16) = "ok"
    detail: string(4096) = ""


Patterns = string(256) | Annotated[list[string(256)], Meta(max_length=10_000)]


class ImpairmentRuleSpec(_Typed):
    """One impairment rule (swarm_bus/_impairment.py validates it again, with its messages)."""

    id: string(128) = ""
    src: Patterns | None = None
    dst: Patterns | None = None
    key: string(512) = "*"
    loss: Probability = 0.0
    burst: Burst | None = None
    latency: Ticks = 0.0
    jitter: Ticks = 0.0
    duplicate: Probability = 0.0
    block: bool = False


