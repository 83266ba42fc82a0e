"""Two joints of a chain reaching their stops within one step, in either order.

Reference: a fixed-step RK4 integration of the independent SymPy chain
(``chain_reference.py``, its freeplay law taken from the deflection), whose steps are split
where any joint reaches or leaves a stop (Illinois, to 1e-13 s), as the reference of
``test_chain_reference_selfcheck.py``; nothing of the package's event handling. The
package's compiled flight kernel (:func:`slenderflight.integrate.flight.fly`, DOP853, rtol
1e-12) flies the same three rigid sections (vacuum, no gravity, two freeplay joints) from
states whose two joints reach their stops 1 microsecond apart, one order and the other
(the initial joint angles swapped); the kernel's step before the contacts is far longer
than that (checked). Checked: the same joints switch in the same order into the same
regions, at the same times (1e-10 s; 9e-14 s seen), and the final states agree (1e-8 of
their scale; 6e-11 seen).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from chain_flight import fly_chain, uniform_sections, vacuum_case
from chain_reference import (
    ChainJoint,
    ChainSection,
    chain_equations,
    kink_fraction,
    rk4_step,
    stop_gaps,
)

from slenderflight.assembly import assemble_chain
from slenderflight.integrate import dop853
from slenderflight.joints import registry

pytestmark = pytest.mark.numerics

SECTIONS = [(1.3, 9.0), (0.9, 6.0), (1.1, 4.0)]  # (length, mass per length), rigid
JOINTS = [(6.0e5, 2.0), (4.0e5, 1.5)]  # (stiffness, total freeplay [deg])
T_END = 0.012
APART = 1e-6  # [s] between the two joints' first contacts
DT = 1e-5  # the reference's step


def _chain():
    case = vacuum_case(0)
    sections = uniform_sections([(length, m, 1e5) for length, m in SECTIONS], 0)
    law = registry.law_named("freeplay").fields
    joints = tuple(law(stiffness=k, freeplay_total_deg=fp) for k, fp in JOINTS)
    model = assemble_chain(case, sections, joints)
    ref = chain_equations(
        [ChainSection(s.length, s.mass_at) for s in sections],
        [ChainJoint(j.stiffness, j.half_width_rad) for j in joints],
    )
    return model, ref


def _start(ref, first: int):
    """Joint ``first`` reaches its upper stop at 1 ms, the other one APART later."""
    h = [j.half_width for j in ref.joints]
    rates = (1.0, 1.2)
    when = [1e-3 + APART, 1e-3 + APART]
    when[first] = 1e-3
    n = ref.n_dof
    y = np.zeros(2 * n)
    y[n] = 5.0  # drifting through the vacuum
    y[3] = h[0] - rates[0] * when[0]
    y[4] = y[3] + h[1] - rates[1] * when[1]
    y[n + 3] = rates[0]
    y[n + 4] = rates[0] + rates[1]
    return y


def _reference(ref, y):
    """RK4 with its steps split at the joints' kinks: the switch times and joints."""
    n = ref.n_dof

    t, switches = 0.0, []
    while t < T_END - 1e-15:
        dt = min(DT, T_END - t)
        new = rk4_step(ref, y, dt)
        g0, g1 = stop_gaps(ref, y), stop_gaps(ref, new)
        crossed = np.nonzero(((g0 < 0) & (g1 >= 0)) | ((g0 > 0) & (g1 <= 0)))[0]
        if crossed.size == 0:
            y, t = new, t + dt
            continue
        # the first crossing in the step (each crossing's fraction by Illinois)
        best = None
        for k in crossed:
            b = kink_fraction(ref, y, dt, k, g0[k], g1[k], 1e-13 / dt)
            if best is None or b < best[0]:
                best = (b, k)
        frac, k = best
        y, t = rk4_step(ref, y, frac * dt), t + frac * dt
        delta = ref.joint_deflections(y[:n])[k]
        switches.append((t, int(k), int(np.sign(delta)) if g1[k] > 0 else 0))
    return switches, y


def _fly(model, y0):
    flown = fly_chain(model, y0, T_END, rate=1.0 / T_END)
    return flown.switches, flown.y[flown.t == T_END][0]


@pytest.mark.parametrize("first", [0, 1], ids=["joint1-first", "joint2-first"])
def test_two_joints_switch_in_time_order(first):
    model, ref = _chain()
    y0 = _start(ref, first)
    want, y_ref = _reference(ref, y0.copy())
    got, y_end = _fly(model, y0)
    # the two first contacts are of the two joints, in the order set up, APART apart
    assert [k for _, k, _ in want[:2]] == [first, 1 - first]
    assert want[1][0] - want[0][0] == pytest.approx(APART, rel=0.5)
    assert len(want) >= 4  # contacts left again and more: the chain rattles
    assert [(k, r) for _, k, r in got] == [(k, r) for _, k, r in want]
    times = np.array([t for t, _, _ in got]) - np.array([t for t, _, _ in want])
    assert np.max(np.abs(times)) < 1e-10, times
    scale = np.maximum(np.abs(y_ref), 1e-3 * np.max(np.abs(y_ref)))
    assert np.max(np.abs(y_end - y_ref) / scale) < 1e-8


def test_the_two_contacts_fall_in_one_step():
    """Before the contacts the kernel's step (no events watched) is over 100 times the
    contacts' separation: both fall inside one step, which the kernel must split."""
    model, ref = _chain()
    y0 = _start(ref, 0)
    grid = np.array([0.0, 1e-3])
    rows = np.empty((2, y0.size))
    limits = np.array([1.0, math.inf, 0.1])
    res = dop853.integrate_segment(
        0.0, y0, 1e-3, 0.0, model.arrays, 1e-12, 1e-14, 0.0, grid, 1, rows, limits,
        np.zeros((3, 0)), np.zeros(0), 10**6, np.zeros(2, np.int64), np.zeros(2),
    )  # fmt: skip
    assert res[9] > 100 * APART
