"""Old logs on new messages: CDR of a recorded (older) layout re-encoded in the current one.

Our messages change only by appended fields (never reordered or retyped), so a log recorded
before an append holds the old schema in its channel, and its CDR bytes end where the old
layout ends. Published as recorded, they would reach subscribers of the new type short.
:func:`layout_upgrade` compares the recorded root fields with the current definition's:

* equal: None (publish the bytes as recorded);
* the recorded fields a prefix of the current ones: a function ``bytes -> bytes`` that decodes
  with the recorded schema and encodes with the current one, the appended fields set to
  "unknown": NaN for floating point, the type's zero for the others (for our messages the
  ``*_NONE`` constants);
* anything else (a field reordered, retyped or removed): :class:`LogSchemaError` naming the type
  and the first field that differs.

The encoder and the ``.msg`` parser are mcap-ros2-support's, the library the reader decodes
with (its ``serialize_dynamic`` is what its own MCAP writer uses; it has no public alias).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from types import SimpleNamespace

from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic
from mcap_ros2._vendor.rosidl_adapter.parser import parse_message_string

from .errors import LogSchemaError
from .ros2msg import SEPARATOR, split_type_name

__all__ = ["root_fields", "layout_upgrade"]

_FLOATS = ("float32", "float64")


def root_fields(type_name: str, schema_text: str) -> list[tuple[str, str]]:
    """(name, type) of the root message's fields in a ``ros2msg`` schema text, in order."""
    pkg, name = split_type_name(type_name)
    root = schema_text.split(SEPARATOR)[0]
    try:
        spec = parse_message_string(pkg, name, root)
    except Exception as exc:  # parse errors of arbitrary schema text: report, never crash
        raise LogSchemaError(f"cannot parse the {type_name} schema: {type(exc).__name__}: "
                             f"{exc}") from exc
    return [(f.name, str(f.type)) for f in spec.fields]


def layout_upgrade(type_name: str, recorded_schema: str, current_schema: str
                   ) -> Callable[[bytes], bytes] | None:
    """None if the layouts are equal, else a converter of recorded CDR to the current layout.

    Raises :class:`LogSchemaError` when the recorded layout is not a prefix of the current one.
    """
    old = root_fields(type_name, recorded_schema)
    new = root_fields(type_name, current_schema)
    if old == new:
        return None
    if new[:len(old)] != old:
        first = next((i for i, (a, b) in enumerate(zip(old, new)) if a != b), min(len(old),
                                                                                   len(new)))
        seen = old[first] if first < len(old) else "(none)"
        want = new[first] if first < len(new) else "(none)"
        raise LogSchemaError(
            f"{type_name}: the recorded layout is not the current one with fields appended "
            f"(field {first}: recorded {seen}, current {want}); it cannot be republished")
    appended = {name: (math.nan if kind in _FLOATS else None) for name, kind in new[len(old):]}
    decode = generate_dynamic(type_name, recorded_schema)[type_name]
    encode = serialize_dynamic(type_name, current_schema)[type_name]
    names = [name for name, _ in old]

    def upgrade(data: bytes) -> bytes:
        msg = decode(data)
        fields = {name: getattr(msg, name) for name in names}
        return bytes(encode(SimpleNamespace(**fields, **appended)))

    return upgrade
