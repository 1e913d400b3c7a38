"""Filling a Warp struct from the host: every field named once (no warp import needed here)."""

from typing import Any, TypeVar

T = TypeVar("T")


def filled(struct: type[T], **fields: Any) -> T:
    """An instance of the Warp struct ``struct`` with each of its fields set from ``fields``; ValueError naming the
    fields that are missing or unknown (a field left unset would be a null array in the kernel)."""
    names = set(struct.vars)  # a wp.struct's fields
    if set(fields) != names:
        raise ValueError(
            f"{struct.__name__}: missing {sorted(names - set(fields))}, unknown {sorted(set(fields) - names)}"
        )
    value = struct()
    for name, field_value in fields.items():
        setattr(value, name, field_value)
    return value
