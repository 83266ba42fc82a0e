"""The slow-flight warning sees stiff joint laws and tiny masses before the flight starts.

The estimate (:func:`slenderflight.cost.estimated_cost`) takes the eigenvalues of the
flight's Jacobian at its initial state, with the joint in the region of its law it starts
in, against DOP853's stability region (|h lambda| <= 5.96 on the imaginary axis, 6.39 on the
negative real axis: the stability polynomial of its tableau, Hairer, Norsett & Wanner I,
Sec. II.10). The two cases of issue 20 flew without a warning: a 1e12 N m/rad
inner_stiffness in the paper's 0.2 deg band (or a 16-breakpoint law with 0 / 1e12 slopes)
flew 0.31 s of flight in 30 s; sections of 1e-6 kg/m took 97 s to fail at t = 0.23 ms.
"""

from __future__ import annotations

import warnings
from importlib.resources import files

import numpy as np
import pytest

import slenderflight as sf
from slenderflight.cost import (
    SLOW_FLIGHT_SECONDS,
    SlowFlightWarning,
    estimated_cost,
    stability_radius,
    warn_if_slow,
)

#: the issue's 16 breakpoints over the paper's band, slopes 1e12 / 0 alternating (the home
#: region, holding delta = 0, is the ninth: 1e12)
BREAKPOINTS = [float(b) for b in np.linspace(-0.1, 0.1, 16)]
ALTERNATING = [0.0 if i % 2 else 1e12 for i in range(17)]


def _stiff_band():
    return sf.paper_case().with_changes(**{"joint.inner_stiffness": 1e12})


def _stiff_piecewise(slopes=ALTERNATING):
    return sf.paper_case().with_changes(
        **{
            "joint.law": "piecewise-linear",
            "joint.stiffness": None,
            "joint.freeplay_total_deg": 0.0,
            "joint.breakpoints_deg": BREAKPOINTS,
            "joint.stiffnesses": slopes,
        }
    )


def _stiff_element():
    return sf.paper_case().with_changes(
        **{
            "joint.law": "hysteresis",
            "joint.hysteresis_stiffness": 1e12,
            "joint.yield_moment": 1e6,
        }
    )


def _light():
    return sf.paper_case().with_changes(
        **{"sections.0.mass_per_length": 1e-6, "sections.1.mass_per_length": 1e-6}
    )


def test_dop853_stability_radius_from_its_tableau():
    """The radius along the imaginary axis is the constant the estimate documents, 5.96,
    and 6.39 on the negative real axis (R(z) of DOP853's tableau, to 1e-3); a growing mode
    gets the imaginary axis's."""
    radius = stability_radius(np.array([1j, -1.0, -1.0 + 1j, 1.0 + 1e3j]))
    assert radius[0] == pytest.approx(5.96, abs=2e-3)
    assert radius[1] == pytest.approx(6.39, abs=5e-3)
    assert 6.3 < radius[2] < 6.8
    assert radius[3] == radius[0]


@pytest.mark.parametrize(
    ("case", "field"),
    [
        (_stiff_band, r"joint\.inner_stiffness = 1e\+12 N m/rad"),
        (_stiff_piecewise, r"joint\.stiffnesses\[8\] = 1e\+12 N m/rad"),
        (_stiff_element, r"joint\.hysteresis_stiffness = 1e\+12 N m/rad"),
    ],
    ids=["inner_stiffness", "piecewise-linear", "hysteresis"],
)
def test_a_stiff_joint_region_warns_naming_its_stiffness(case, field):
    """The issue's joint cases with the default method (auto), and a hysteretic element of
    the same stiffness (elastic at the start): the joint mode, sqrt(K/I) = 4.35e6 rad/s on
    the vehicle's 0.0528 kg m^2 about the joint, is excited by the initial state (auto's
    DOP853 was held at h omega = 1.5, 1.02 M evaluations in 0.02 s, and never went over to
    Radau), so the estimate counts it: above the threshold, naming the field and what to
    change."""
    case = case()
    model = sf.assemble(case)
    cost = estimated_cost(model, case.solver)
    assert case.solver.method == "auto"
    assert cost["cause"] == "structure"
    assert cost["omega_top"] == pytest.approx(4.35e6, rel=0.01)
    assert cost["wall_time_s"] > 10 * SLOW_FLIGHT_SECONDS
    with pytest.warns(SlowFlightWarning, match=field + r".*sqrt\(K/I\).*softer law.*Radau"):
        warn_if_slow(model, case.solver)


def test_tiny_masses_warn_naming_the_mass():
    """Sections of 1e-6 kg/m (a 5e-6 kg vehicle): the Jacobian's top eigenvalue at the
    start, 1.09e7 rad/s, is the two sections bending together on that inertia (their strain
    energies hold 0.46 and 0.50 of the mode's kinetic energy); the warning names the
    bending over the mass per length, the field to check, and the section's mass."""
    case = _light()
    model = sf.assemble(case)
    cost = estimated_cost(model, case.solver)
    assert cost["omega_top"] == pytest.approx(1.09e7, rel=0.02)
    match = r"bending.*sections\.1\.mass_per_length, a section of 2\.5e-06 kg"
    with pytest.warns(SlowFlightWarning, match=match):
        warn_if_slow(model, case.solver)


@pytest.mark.parametrize("case", [_stiff_band, _stiff_piecewise, _light])
def test_simulate_warns_before_the_first_step(case):
    """simulate issues the warning before it integrates: raised as an error, it leaves
    simulate before any step of the full 600 s flight (which would take hours; the budget
    stops it at its first pause, about 240 k evaluations, should it start)."""
    model = sf.assemble(case())
    steps = []
    with warnings.catch_warnings():
        warnings.simplefilter("error", SlowFlightWarning)
        with pytest.raises(SlowFlightWarning):
            sf.simulate(model, progress=steps.append, max_wall_time=1e-9)
    assert steps == []


def _hpr():
    return sf.load_case(files("slenderflight") / "examples" / "hpr_m2245.toml")


@pytest.mark.parametrize(
    "case",
    [*(lambda n=n: sf.paper_case(n) for n in range(5)), _hpr],
    ids=[*(f"paper-{n}-modes" for n in range(5)), "hpr-m2245"],
)
@pytest.mark.parametrize("method", ["auto", "DOP853"])
def test_the_packaged_cases_do_not_warn(case, method):
    """The paper case with 0..4 modes and the hpr-m2245 example, with auto and DOP853:
    no warning (their estimates are 0.02-22 s, and 0.06 s)."""
    case = case()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_if_slow(sf.assemble(case), case.solver.model_copy(update={"method": method}))


def test_a_stiff_stop_the_flight_only_touches_does_not_warn():
    """A 1e12 N m/rad stop beyond the paper's slack band, or the issue's piecewise law with
    its slack regions around zero: the joint starts slack and only touches the stiff
    regions in contacts of a few microseconds each (flown: 0.5 s of the stop's flight, 1 166
    contacts, in 109 k evaluations; 1 s of the law's in 458 k), so the estimate leaves them
    out and does not warn."""
    slack_home = [1e12 if i % 2 else 0.0 for i in range(17)]
    for case in (
        sf.paper_case().with_changes(**{"joint.stiffness": 1e12}),
        _stiff_piecewise(slack_home),
    ):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            warn_if_slow(sf.assemble(case), case.solver)


def test_a_failed_flight_names_what_the_estimate_found():
    """Rigid sections of 1e-6 kg/m: the warning comes first, and the flight's FAILED status
    (the step below round-off at t = 4.7e-5 s, after 3 544 evaluations) repeats its
    reason, so that a result read later (a study's row, a report) says why."""
    case = sf.paper_case(0).with_changes(
        **{"sections.0.mass_per_length": 1e-6, "sections.1.mass_per_length": 1e-6}
    )
    with pytest.warns(SlowFlightWarning, match="mass is 5e-06 kg"):
        traj = sf.simulate(sf.assemble(case))
    assert traj.status is sf.Status.FAILED, traj.message
    assert "step size fell below round-off" in traj.message
    assert "estimated slow before the flight" in traj.message
    assert "mass is 5e-06 kg" in traj.message


def test_a_coupled_joint_and_bending_mode_is_not_called_the_loads():
    """Reference: the strain energies of the limiting mode. With five modes per section and a
    linear joint (no band), the fastest mode shares its energy between the joint's spring
    (about 0.38) and the bending (about 0.6): no single share holds half, together they hold
    nearly all, so the cause named is elastic, not the loads on the inertia."""
    from slenderflight.cost import _source, stiff_spectrum

    case = sf.paper_case(5).with_changes(**{"joint.freeplay_total_deg": 0.0})
    model = sf.assemble(case)
    spectrum = stiff_spectrum(model, case.solver)
    lam = spectrum["lam"]
    top = int(np.argmax(np.abs(lam) / stability_radius(lam)))  # the smallest stable step
    kind, _ = _source(model, spectrum, top)
    assert kind in ("joint", "section")
