"""The joint-law interface's contract, checked for every registered law
(:mod:`slenderflight.joints.interface`; docs/design/chains.md, step 2).

References: calculus and the law's own definitions, nothing from the kernels:

* ``dE/d delta = M_spring`` for the stored energy (a complex-step derivative, which also
  checks that the compiled functions are complex-step safe: the imaginary part of a real
  law's value is its derivative);
* the tangent a linearisation takes in a region is ``d(M_spring + M_slider)/d delta`` there
  and its dashpot ``dM_contact/d rate`` at the stop's edge (complex step);
* the spring's moment is continuous at every deflection level the law watches (the moment
  of the region left and of the region entered agree there);
* each watched deflection level bounds the region it is watched from: just inside it, the
  law's ``region`` of the state is the watched region, just past it the region named next;
* a region the law holds has no deflection event, and only its break-away (``STICK``).

Each law is exercised through a case of its own (``EXAMPLES``), assembled as a user's would
be; every registered law must have one, so a new law's module cannot skip its contract.
"""

from __future__ import annotations

import numpy as np
import pytest

import slenderflight as sf
from slenderflight.io import case_from_toml, case_to_toml
from slenderflight.joints import registry
from slenderflight.joints.interface import MAX_EVENTS_PER_JOINT
from slenderflight.joints.law import DECIDE, DEFLECTION, EXACT, STICK

from conftest import case_dict

pytestmark = pytest.mark.numerics

H = 1e-30  # complex step
STOPS = {"stiffness": 6.0e5, "freeplay_total_deg": 0.2}
EXAMPLES = {
    "freeplay": {**STOPS, "inner_stiffness": 2.0e4, "contact_damping": 250.0},
    "piecewise-linear": {
        "law": "piecewise-linear",
        "breakpoints_deg": [-0.15, 0.05, 0.3],
        "stiffnesses": [8.0e5, 2.0e4, 4.0e5, 9.0e5],
        "preload": 50.0,
        "contact": "hunt-crossley",
        "contact_damping": 3.0e5,
    },
    "friction": {
        **STOPS,
        "law": "friction",
        "friction_moment": 40.0,
        "static_friction_moment": 60.0,
    },
    "hysteresis": {
        **STOPS,
        "law": "hysteresis",
        "hysteresis_stiffness": 3.0e4,
        "yield_moment": 80.0,
    },
    "rigid": {"rigid": True},
}
MEMORY = 2e-4  # a hysteretic element's slider away from zero


def _law_and_arrays(name):
    d = case_dict(0)
    d["joint"] = EXAMPLES[name]
    model = sf.assemble(sf.case_from_dict(d))
    law = registry.law_of_joint(model.case.joint)
    return law, model


def _regions(law, model):
    """Every region a flight can reach: the law's regions of states across its range and
    its linearisation's bounds, closed under its own transitions (the regions its watched
    events enter, and what it decides at a decided event for a small and a large holding
    moment of either sign)."""
    table, params = model.arrays.joint_tables[0], model.arrays.joint_parameters[0]
    todo = set(law.states(model.case.joint).values())
    for d in np.linspace(-0.01, 0.01, 81):
        for rate in (-1.0, 0.0, 1.0):
            todo.add(
                int(
                    law.initial(
                        d, rate, 0.0, table, params, law.region(d, rate, table, params, EXACT)
                    )[0]
                )
            )
    seen = set()
    while todo:
        region = todo.pop()
        seen.add(region)
        for _, _, kind, nxt in _watched(law, region, table, params, MEMORY):
            if nxt != DECIDE:
                found = {int(nxt)}
            else:
                found = {
                    int(law.decide(kind, region, 0.0, hold, table, params, MEMORY)[0])
                    for hold in (-1e6, -1e-3, 1e-3, 1e6)
                }
            todo |= found - seen
    return sorted(seen)


def _watched(law, region, table, params, memory):
    levels, directions = np.empty(MAX_EVENTS_PER_JOINT), np.empty(MAX_EVENTS_PER_JOINT)
    kinds = np.empty(MAX_EVENTS_PER_JOINT, dtype=np.int64)
    nexts = np.empty(MAX_EVENTS_PER_JOINT, dtype=np.int64)
    n = law.watch(region, table, params, memory, levels, directions, kinds, nexts)
    assert 0 <= n <= MAX_EVENTS_PER_JOINT
    return [(levels[i], directions[i], kinds[i], nexts[i]) for i in range(n)]


def test_every_registered_law_has_a_contract_case():
    assert set(EXAMPLES) == set(registry.NAMES)
    assert registry.NAMES == tuple(sorted(registry.NAMES, key=lambda n: n.replace("-", "_")))


@pytest.mark.parametrize("name", registry.NAMES)
def test_energy_derivative_is_the_spring_moment(name):
    law, model = _law_and_arrays(name)
    table, params = model.arrays.joint_tables[0], model.arrays.joint_parameters[0]
    for d in np.linspace(-0.006, 0.006, 37):
        z = complex(d, H)
        slope = law.energy(z, table, params, MEMORY).imag / H
        spring = law.moment(d, 0.0, table, params, EXACT, MEMORY)[0]
        assert slope == pytest.approx(spring, rel=1e-12, abs=1e-9), d


@pytest.mark.parametrize("name", registry.NAMES)
def test_tangent_is_the_derivative_of_the_law(name):
    law, model = _law_and_arrays(name)
    table, params = model.arrays.joint_tables[0], model.arrays.joint_parameters[0]
    for region in _regions(law, model):
        if law.held(region, params):
            continue
        # a deflection inside the region: the spring's region from the state
        inside = [
            d
            for d in np.linspace(-0.01, 0.01, 401)
            if law.region(d, 0.0, table, params, region) == region
        ]
        if not inside:
            continue
        d = inside[len(inside) // 2]
        spring, _, slider = law.moment(complex(d, H), 0.0, table, params, region, MEMORY)
        k, c = law.tangent(table, params, region)
        assert (spring + slider).imag / H == pytest.approx(k, rel=1e-12, abs=1e-9), region
        # the dashpot at the edge of the stops (where a Hunt-Crossley term is zero)
        edge = law.breakpoints(table, params)
        side = edge[edge > 0.0] if region > 0 else edge[edge < 0.0]
        if side.size and region != 0:
            at = side.min() if region > 0 else side.max()
            contact = law.moment(at, complex(0.0, H), table, params, region, MEMORY)[1]
            assert contact.imag / H == pytest.approx(c, rel=1e-12, abs=1e-12), region


@pytest.mark.parametrize("name", registry.NAMES)
def test_watched_levels_bound_their_region_and_the_moment_is_continuous(name):
    law, model = _law_and_arrays(name)
    table, params = model.arrays.joint_tables[0], model.arrays.joint_parameters[0]
    for region in _regions(law, model):
        events = _watched(law, region, table, params, MEMORY)
        if law.held(region, params):
            assert all(kind == STICK for _, _, kind, _ in events), (region, events)
            continue
        levels = [e for e in events if e[2] == DEFLECTION and e[3] != DECIDE]
        # the first level each way is the region's bound (a slider's level beyond a spring
        # breakpoint is never reached in this region)
        first = [
            min((e for e in levels if e[1] > 0), default=None, key=lambda e: e[0]),
            max((e for e in levels if e[1] < 0), default=None, key=lambda e: e[0]),
        ]
        for level, direction, _, nxt in filter(None, first):
            eps = 1e-9 * max(1.0, abs(level))
            before, after = level - direction * eps, level + direction * eps
            rate = float(direction)
            assert law.region(before, rate, table, params, region) == region
            if law.region(after, rate, table, params, region) != nxt:
                # a slider's level (the same spring region, a new mode): the state alone
                # does not say the mode, the event does
                assert nxt != region and (nxt - region) % 64 == 0, (region, nxt)
            left = law.moment(level, 0.0, table, params, region, MEMORY)[0]
            right = law.moment(level, 0.0, table, params, nxt, MEMORY)[0]
            assert left == pytest.approx(right, rel=1e-12, abs=1e-9), (region, nxt)


@pytest.mark.parametrize("name", registry.NAMES)
def test_names_sides_and_outcomes_cover_every_region(name):
    law, model = _law_and_arrays(name)
    for region in _regions(law, model):
        assert isinstance(law.region_name(region), str) and law.region_name(region)
        assert law.side(region) in (-1, 0, 1)
        assert law.outcome(region) in ("slack", "band") or law.outcome(region).startswith(
            ("lower", "upper")
        )
    states = law.states(model.case.joint)
    assert (name == "rigid") == (not states)


@pytest.mark.parametrize("name", registry.NAMES)
def test_fields_are_the_laws_and_round_trip(name):
    """The law's case fields: a :class:`JointFields` tagged with the law's name; the case's
    joint is that class; its TOML dump reads back to an equal joint (and case)."""
    from slenderflight.joints.fields import JointFields

    law = registry.law_named(name)
    assert issubclass(law.fields, JointFields)
    assert law.fields.model_fields["law"].annotation.__args__ == (name,)
    d = case_dict(0)
    d["joint"] = EXAMPLES[name]
    case = sf.case_from_dict(d)
    assert type(case.joint) is law.fields and case.joint.law == name
    assert case_from_toml(case_to_toml(case)) == case


@pytest.mark.parametrize("name", registry.NAMES)
def test_every_laws_keys_at_their_defaults_are_dropped(name):
    """A [joint] table with every other law's keys at their defaults (what dumps before the
    laws had their own fields wrote) reads as the law's own fields alone; one such key at
    another value is an error naming it and the law it belongs to."""
    d = case_dict(0)
    own = registry.law_named(name).fields.model_fields
    legacy = {}
    for other in registry.LAWS:
        for key, info in other.fields.model_fields.items():
            default = info.get_default(call_default_factory=True)
            if key not in own and key not in ("law", "rigid") and default is not None:
                legacy[key] = default
    d["joint"] = {**legacy, **EXAMPLES[name]}
    if name == "rigid":
        d["joint"]["law"] = "freeplay"  # the rigid joint's dump used to say so
    assert sf.case_from_dict(d).joint == sf.case_from_dict({**d, "joint": EXAMPLES[name]}).joint
    key = next(k for k, v in legacy.items() if isinstance(v, float))
    d["joint"] = {**EXAMPLES[name], key: legacy[key] + 1.0}
    with pytest.raises(sf.CaseError, match=rf"joint\.{key}: "):
        sf.case_from_dict(d)
