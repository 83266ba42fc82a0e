"""The joint law as one interface: what a law module under :mod:`slenderflight.joints`
provides, and the one object, ``LAW``, through which the rest of the package uses it.

A law module defines ``LAW = JointLaw(...)``; :mod:`slenderflight.joints.registry` finds
every such module (no list to edit) and builds from them the compiled dispatchers the
kernels call with the joint's law id (``ModelArrays.joint_kind``), its table and its
parameter array (``joint_table``, ``joint_params``, both what :attr:`JointLaw.pack` makes
of the case's joint).

**Compiled part** (``@njit`` functions of fixed signatures, complex-step safe in
``delta``/``rate``; a *region* is an integer code of the law's state, ``EXACT`` meaning "from
the deflection"; *memory* a float the law keeps between events):

* ``moment(delta, rate, table, params, region, memory) -> (spring, contact, slider)``:
  the moments [N m], acting ``+M`` on the aft pitch, of ``region``'s law continued
  smoothly past its boundaries (the step that crosses one integrates a smooth law);
* ``energy(delta, table, params, memory)``: the stored energy [J], ``dE/d delta = spring``;
* ``watch(region, table, params, memory, levels, directions, kinds, nexts) -> count``: the
  events that end ``region`` (at most :data:`MAX_EVENTS_PER_JOINT`) in the kernel's event
  vocabulary: a deflection level (``DEFLECTION``), a rate level (``RATE``), or the holding
  moment reaching a level (``STICK``); ``nexts`` the region entered or ``DECIDE``;
* ``decide(kind, region, delta, hold, table, params, memory) -> (region, memory)``: the
  region entered at a ``DECIDE`` event of ``kind``; ``hold`` is the moment that would hold
  the joint (the kernel computes it: a law never calls the dynamics);
* ``held(region, params) -> bool``: the joint is held (the constraint ``delta_dot = 0``);
* ``free_region(region, params)``: the region whose forces the holding moment is taken from;
* ``region(delta, rate, table, params, region) -> region``: the region of a state, keeping
  what the law holds through a restart (``EXACT``: from the state alone);
* ``initial(delta, rate, hold, table, params, spring) -> (region, memory)``: the region and
  memory the flight starts in, ``spring = region(..., EXACT)``.

**Case fields**: ``fields``, a subclass of :class:`slenderflight.joints.fields.JointFields`
whose ``law`` is ``Literal[name]``: the ``[joint]`` keys of the law with their bounds and
checks; the case schema is the union of every law's.

**Python part**: ``pack`` (the case's fields to ``(table, params)``; ``inertia()`` gives the
vehicle's inertia about the joint, for a restitution), ``states`` (the linearisation's
bounds: names to regions), ``tangent`` (a region's stiffness and dashpot),
``default_region``, ``region_name``, ``outcome`` (the name of a region as a flight's
outcome: its stop, without what the law keeps besides), ``side`` (-1, 0, +1: the lower stop,
the band, the upper stop, for the time on each), ``breakpoints`` (deflections to draw),
``stiffness_source`` (the case fields that set a region's stiffness), ``regions_of`` (the
region of each sample of a law whose region is a function of the state), ``memory_along``
(the memory at each sample from the memory at the law's events), and the flags ``stateful``
(the region is not a function of the state: the samples take it from the events),
``scipy_ok`` (the SciPy reference can fly it) and ``hold_reported`` (a held joint's moment
is reported as its joint moment)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: The most events one joint's law may watch at a time.
MAX_EVENTS_PER_JOINT = 6


@dataclass(frozen=True)
class JointLaw:
    """One joint law (see the module doc)."""

    name: str
    #: the case fields (a :class:`slenderflight.joints.fields.JointFields` whose ``law`` is
    #: ``Literal[name]``)
    fields: type
    # compiled
    moment: Callable
    energy: Callable
    watch: Callable
    decide: Callable
    held: Callable
    free_region: Callable
    region: Callable
    initial: Callable
    # Python
    pack: Callable[..., tuple[np.ndarray, np.ndarray]]
    states: Callable[..., dict[str, int]]
    tangent: Callable[[np.ndarray, np.ndarray, int], tuple[float, float]]
    default_region: Callable[[np.ndarray, np.ndarray], int]
    region_name: Callable[[int], str]
    outcome: Callable[[int], str]
    side: Callable[[int], int]
    breakpoints: Callable[[np.ndarray, np.ndarray], np.ndarray]
    stiffness_source: Callable[..., str]
    regions_of: Callable[..., np.ndarray]
    memory_along: Callable[..., np.ndarray]
    stateful: bool = False
    scipy_ok: bool = True
    hold_reported: bool = False
