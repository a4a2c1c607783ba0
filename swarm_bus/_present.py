"""robots_present's compact wire form (protocol version 2): a bitmap over the scenario's robot list.

An Activity lists the teammates its sender has heard within tau: N - 1 ids at N robots, every
broadcast, to every process (N-squared on the bus). Every process of a run reads the same
scenario, so the list goes as `present_mask`: the lowercase hex of the sum of 2**i over the
robots i present, i their position in the scenario's robot list (100 robots: at most 25
characters, for about 400 bytes of ids). A receiver gives the decoded message its list back
(ActivityGuard), so everything after the receive path sees `robots_present` as sent.

The list is always sorted (the ALLIANCE core keeps it so), and the mask gives it back sorted:
a list that is not strictly sorted, or names a robot outside the scenario, goes as the list.
Pure: no Zenoh.
"""

from __future__ import annotations

MAX_MASK_CHARS = 2500  # hex digits: 10,000 robots (the wire's bound; a receiver's is its scenario's)


def present_mask(ids, index: dict[str, int]) -> str | None:
    """The mask of `ids` over the robots `index` numbers (id -> position in the scenario), or None
    when the list cannot be said so (not strictly sorted, or an id the scenario does not have)."""
    mask = 0
    prev = None
    for rid in ids:
        i = index.get(rid)
        if i is None or (prev is not None and rid <= prev):
            return None
        mask |= 1 << i
        prev = rid
    return format(mask, "x") if mask else ""


def mask_fits(mask: str, robots: int) -> bool:
    """Whether `mask` (already checked to be lowercase hex) sets no bit beyond `robots` robots."""
    return len(mask) <= (robots + 3) // 4 and not int(mask or "0", 16) >> robots


def present_from_mask(mask: str, order) -> list[str]:
    """The sorted ids a mask sets over the scenario's robot list `order`; ValueError for a bit
    beyond it."""
    if not mask_fits(mask, len(order)):
        raise ValueError("present_mask sets a robot beyond the scenario's")
    m = int(mask or "0", 16)
    out = []
    i = 0
    while m:
        if m & 1:
            out.append(order[i])
        m >>= 1
        i += 1
    out.sort()
    return out


def wire_activity(msg, index: dict[str, int]):
    """The Activity to publish for `msg`: itself, or a copy whose robots_present goes as its mask
    (`msg`, what the robot and an in-process run keep, is left as it is)."""
    import msgspec

    if not msg.robots_present or msg.present_mask:
        return msg
    mask = present_mask(msg.robots_present, index)
    if mask is None:
        return msg
    return msgspec.structs.replace(msg, robots_present=[], present_mask=mask)
