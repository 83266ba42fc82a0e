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

import numpy as np
from numba import njit

import slenderflight.joints as _package
from slenderflight.joints.interface import JointLaw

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
    return "rigid" if joint.rigid else joint.law
