"""Parse ``MODEL:IDS`` servo specs (``xl430-w250:1-8``, ``sts3215:11,12,20-22``)."""

from __future__ import annotations

from gaitbot.servo.catalog import ANY_SERVO_ID_MAX, CatalogError, ServoModel, max_servo_id
from gaitbot.servo.servo_file import get_servo


def parse_ids(text: str, top: int = ANY_SERVO_ID_MAX) -> list[int]:
    """``"1-3,7"`` -> ``[1, 2, 3, 7]``; ids 0..top (default: the highest any protocol allows)."""
    ids: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        try:
            a = int(lo)
            b = int(hi) if sep else a
        except ValueError:
            raise CatalogError(f"bad servo ids {text!r}; expected e.g. 1-8 or 1,3,5") from None
        if not 0 <= a <= b <= top:
            raise CatalogError(f"bad servo ids {text!r}; ids run 0..{top}, low-high")
        ids.extend(range(a, b + 1))
    return ids


def parse_servo_specs(specs: list[str]) -> list[tuple[int, ServoModel]]:
    """``["xl430-w250:1-2"]`` -> ``[(1, model), (2, model)]``; one protocol family, unique ids."""
    out: list[tuple[int, ServoModel]] = []
    for spec in specs:
        name, sep, ids = spec.rpartition(":")  # a servo file path may hold no colon, ids never do
        if not sep or not ids:
            raise CatalogError(f"bad --servo {spec!r}; expected MODEL:IDS, e.g. xl430-w250:1-8")
        model = get_servo(name.strip())
        out.extend((i, model) for i in parse_ids(ids, max_servo_id(model.protocol)))
    families = {m.protocol for _, m in out}
    if len(families) > 1:
        raise CatalogError("one emulator holds servos of one protocol family; got "
                           + ", ".join(sorted(p.value for p in families)))
    seen: set[int] = set()
    for i, _ in out:
        if i in seen:
            raise CatalogError(f"servo id {i} given twice; ids must be unique")
        seen.add(i)
    return out
