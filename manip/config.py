"""Frozen experiment configs: overriding fields from the command line (--set FIELD=VALUE)."""
from __future__ import annotations

import dataclasses
import math
import typing

from .errors import InputError


def _parse(value: str, typ, name: str):
    """``value`` as a ``typ`` (bool, int, finite float, str, an optional or a tuple of these)."""
    shown = value if len(value) <= 60 else value[:60] + "..."
    origin = typing.get_origin(typ)
    if origin is typing.Union or str(origin) == "<class 'types.UnionType'>":
        args = [a for a in typing.get_args(typ) if a is not type(None)]
        if value.lower() == "none" and len(args) < len(typing.get_args(typ)):
            return None
        typ = args[0]
        origin = typing.get_origin(typ)
    if origin is tuple:
        inner = typing.get_args(typ)[0]
        return tuple(_parse(v, inner, name) for v in value.split(",") if v.strip())
    if typ is bool:
        if value.lower() in ("1", "true", "yes", "on"):
            return True
        if value.lower() in ("0", "false", "no", "off"):
            return False
        raise InputError(f"--set {name}={shown}: expected true or false")
    if typ in (int, float):
        try:
            v = typ(value)
        except ValueError:
            raise InputError(f"--set {name}={shown}: expected {typ.__name__}") from None
        if typ is float and not math.isfinite(v):
            raise InputError(f"--set {name}={shown}: expected a finite number")
        return v
    if typ is str:
        return value
    raise InputError(f"--set {name}: this field cannot be set from the command line")


def apply_overrides(cfg, assignments: list[str]):
    """A copy of the frozen dataclass ``cfg`` with FIELD=VALUE assignments applied."""
    hints = typing.get_type_hints(type(cfg))
    fields = {f.name for f in dataclasses.fields(cfg) if f.init}
    changes = {}
    for a in assignments or ():
        name, sep, value = a.partition("=")
        name = name.strip().replace("-", "_")
        if not sep:
            raise InputError(f"--set {a[:60]!r}: expected FIELD=VALUE")
        if name not in fields:
            raise InputError(f"--set {name[:60]!r}: unknown field; expected one of {', '.join(sorted(fields))}")
        changes[name] = _parse(value.strip(), hints[name], name)
    return dataclasses.replace(cfg, **changes)
