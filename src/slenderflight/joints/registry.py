"""The joint laws found in :mod:`slenderflight.joints`, and the compiled dispatchers the
kernels call with a joint's law id.

Every module of the package that defines ``LAW`` (a
:class:`~slenderflight.joints.interface.JointLaw`) is a law; ids follow the modules' names
in sorted order. Adding a law is adding a module: nothing here or in the kernels lists the
laws.

The dispatchers (``law_moment(kind, ...)`` and the others of the interface) are generated as
``if kind == 0: ... elif ...`` source over the laws' compiled functions and inlined into
their callers. A cached caller does not see the dispatcher change when a law is added, so
the model carries ``law_token`` (one float per law, :func:`law_token`) in its arrays: the
callers' signatures, and so their cache entries, change with the number of laws.
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Annotated, Any, Union

import numpy as np
from numba import njit
from pydantic import Discriminator, Tag

import slenderflight.joints as _package
from slenderflight.joints.interface import JointLaw
from slenderflight.schema import field_error

_NOT_LAWS = ("interface", "registry")


def _discover() -> tuple[JointLaw, ...]:
    laws = []
    for info in sorted(pkgutil.iter_modules(_package.__path__), key=lambda i: i.name):
        if info.name.startswith("_") or info.name in _NOT_LAWS:
            continue
        module = importlib.import_module(f"{_package.__name__}.{info.name}")
        law = getattr(module, "LAW", None)
        if isinstance(law, JointLaw):
            laws.append(law)
    return tuple(laws)


LAWS: tuple[JointLaw, ...] = _discover()
NAMES: tuple[str, ...] = tuple(law.name for law in LAWS)
if len(set(NAMES)) != len(NAMES):
    raise ImportError(f"two joint-law modules give the same law name: {NAMES}")


def kind_of(name: str) -> int:
    """The law id of law ``name``."""
    return NAMES.index(name)


def law_named(name: str) -> JointLaw:
    return LAWS[kind_of(name)]


def law_token() -> tuple[float, ...]:
    """``ModelArrays.law_token``: one 0.0 per law (see the module doc)."""
    return (0.0,) * len(LAWS)


#: the linear spring (a linearised joint) and the held joint, for the linearisation
LINEAR = kind_of("freeplay")
HELD = kind_of("rigid")


def _dispatcher(function: str, args: str):
    """``law_<function>(kind, <args>)``: law ``kind``'s compiled ``function``."""
    lines = [f"def law_{function}(kind, {args}):"]
    for i in range(len(LAWS)):
        lines.append(f"    {'if' if i == 0 else 'elif'} kind == {i}:")
        lines.append(f"        return _f{i}({args})")
    lines.append(f"    return _f0({args})")  # not reached: the ids are the laws'
    scope = {f"_f{i}": getattr(law, function) for i, law in enumerate(LAWS)}
    exec(compile("\n".join(lines), f"<joint law dispatcher {function}>", "exec"), scope)  # noqa: S102
    return njit(inline="always")(scope[f"law_{function}"])


law_moment = _dispatcher("moment", "delta, rate, table, params, region, memory")
law_energy = _dispatcher("energy", "delta, table, params, memory")
law_watch = _dispatcher("watch", "region, table, params, memory, levels, directions, kinds, nexts")
law_decide = _dispatcher("decide", "ev_kind, region, delta, hold, table, params, memory")
law_held = _dispatcher("held", "region, params")
law_free_region = _dispatcher("free_region", "region, params")
law_region = _dispatcher("region", "delta, rate, table, params, region")
law_initial = _dispatcher("initial", "delta, rate, hold, table, params, spring")


def pack(joint, inertia) -> tuple[int, np.ndarray, np.ndarray]:
    """``(kind, table, params)`` of a validated joint (``inertia()``: the vehicle's inertia
    about it, asked only by a law that needs it)."""
    law = law_of_joint(joint)
    table, params = law.pack(joint, inertia)
    return (
        kind_of(law.name),
        np.ascontiguousarray(table, float),
        np.ascontiguousarray(params, float),
    )


def law_of_joint(joint) -> JointLaw:
    """The law of a validated joint."""
    return law_named(joint_law_name(joint))


def joint_law_name(joint) -> str:
    return joint.law


# ---------------------------------------------------------------------------------------
# The joint's case schema: the union of the laws' fields, tagged by law
# ---------------------------------------------------------------------------------------
#: the law of a [joint] table that names none
DEFAULT_LAW = "freeplay"


def _tag(value: Any) -> str | None:
    if isinstance(value, dict):
        return "rigid" if value.get("rigid") is True else value.get("law", DEFAULT_LAW)
    return getattr(value, "law", None)


JointSchema = Annotated[
    Union[tuple(Annotated[law.fields, Tag(law.name)] for law in LAWS)],  # noqa: UP007
    Discriminator(
        _tag,
        custom_error_type="joint_table",
        custom_error_message="Input should be a table of the joint's law and its fields",
    ),
]
"""The type of a case's joint: the fields of the law it names (``law``, default
``"freeplay"``; ``rigid = true`` is the rigid law)."""


def _same(value: Any, default: Any) -> bool:
    if isinstance(value, bool) != isinstance(default, bool):
        return False
    try:
        return bool(value == default)
    except Exception:  # noqa: BLE001 - any value that does not compare is not the default
        return False


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 64 else text[:60] + "..."


def normalise_joint(data: Any) -> Any:
    """A ``[joint]`` table as its law's fields take it.

    * ``rigid = true`` is the rigid law (a ``law = "freeplay"`` beside it, as older dumps
      wrote, is dropped), ``rigid = false`` the law named by ``law``;
    * a key of another law at that law's default is dropped: older dumps wrote every law's
      keys. At another value it is an error naming the law it belongs to;
    * an unknown ``law`` is an error listing the laws.

    Anything else (an unknown key, a bad value) is left to the law's fields."""
    if not isinstance(data, dict):
        return data
    data = dict(data)
    if "rigid" in data:
        rigid = data["rigid"]
        if rigid is True:
            if data.get("law", "rigid") not in (DEFAULT_LAW, "rigid"):
                raise field_error("law", law_named("rigid").fields.foreign("law", DEFAULT_LAW))
            data.pop("law", None)
        elif rigid is False:
            if data.get("law") == "rigid":
                raise field_error("rigid", 'law = "rigid" is rigid = true')
            del data["rigid"]
        else:
            raise field_error("rigid", f"Input should be true or false (got {_shown(rigid)})")
    name = _tag(data)
    if not isinstance(name, str) or name not in NAMES:
        allowed = ", ".join(repr(n) for n in NAMES[:-1]) + f" or {NAMES[-1]!r}"
        raise field_error("law", f"Input should be {allowed} (got {_shown(name)})")
    own = law_named(name).fields
    for key in list(data):
        if key in own.model_fields:
            continue
        owners = [law for law in LAWS if key in law.fields.model_fields]
        if not owners:
            continue  # an unknown key: the law's fields name it
        defaults = [
            law.fields.model_fields[key].get_default(call_default_factory=True) for law in owners
        ]
        if all(_same(data[key], d) for d in defaults):
            del data[key]
        else:
            raise field_error(key, own.foreign(key, owners[0].name))
    return data


def field_names() -> list[str]:
    """Every key a ``[joint]`` table may hold, over all laws."""
    names: dict[str, None] = {}
    for law in LAWS:
        names.update(dict.fromkeys(law.fields.model_fields))
    return list(names)
