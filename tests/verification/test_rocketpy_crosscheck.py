"""The rigid vehicle against RocketPy (``validation/rocketpy_crosscheck.py``, the optional
``crosscheck`` extra; skipped without RocketPy).

The example ``validation/rigid_crosscheck.toml`` (rigid sections and a rigid joint,
``[joint] rigid = true``, drag, 3 kN for 2 s, a 20 s flight) is flown by slenderflight and
by an independent rigid 6-DOF RocketPy model with the same aerodynamics
(``aero = "exact"``). Measured relative differences with RocketPy 1.13.0 (rtol 1e-10 for
both codes):

==================  =========
range               2.85e-11
apogee              9.84e-11
time of flight      5.57e-11
impact speed        1.35e-11
==================  =========

They fall with the tolerance (at most 4.4e-9 at rtol 1e-8, 2.7e-13 at 1e-12) and are 4.7e-10
at most with RocketPy's DOP853, RK45 or Radau: integration error. The bound, 1e-8, is 100
times the largest at rtol 1e-10 and below what the old 1e9 N m/rad spring's compliance gave
(3.8e-8, ``test_joint_compliance_is_seen``); a real disagreement is far above it: RocketPy's
own Barrowman law alone moves the range by 4.6e-6 (the example without drag), its
body-axis drag by 1.5e-3 (``test_model_difference_is_seen``).

Burn-off (``validation/burn_crosscheck.toml``: the example on a made-up O motor,
``validation/o13400.eng``, whose 30 kg grain is 23 % of the vehicle at ignition) against a
RocketPy ``GenericMotor`` burnt the same way. RocketPy's variable-mass equations differ
from slenderflight's (docs/model.md section 6.1) by two bugs of RocketPy 1.13 and, with
them fixed (``eom = "fixed"``), by one term: ``m'' (r_noz - r_p)``, the rate of change of
the internal gas flow's relative momentum as the mass flow changes, which RocketPy adds to
the thrust curve and slenderflight takes to be in it (a stand's thrust); the pitch
equations are the same (``validation/README.md``, "Burn-off"). Given slenderflight's
variable-mass terms in place of RocketPy's internal flow (``eom = "slenderflight"``) the
right-hand sides agree to 7.0e-10 (8.3e-13 in pitch) and the flights to 7.2e-8 (LSODA at
rtol 1e-10):

==================  =========
range               4.50e-08
apogee              7.18e-08
time of flight      3.27e-08
impact speed        8.37e-09
==================  =========

at most 1.9e-7 with LSODA at rtol 1e-8 to 1e-12, at most 6.9e-8 with DOP853, RK45 or
Radau: the step of RocketPy's motor tables (5e-5 s; 2.5e-5 s gives 3.5e-8, 2.5e-4 s
3.3e-7) and its integrators stepping across their kinks. The bound, 1e-6, is 14 times the
largest at rtol 1e-10 and 25 times below the model difference that is left at ``fixed``,
2.5e-5 in apogee, 1.3e-5 in range (``test_burn_off_model_differences_are_seen``).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "validation" / "rocketpy_crosscheck.py"
EXAMPLE = ROOT / "validation" / "rigid_crosscheck.toml"
BURN = ROOT / "validation" / "burn_crosscheck.toml"
#: the rigid example, rtol 1e-10
RIGID_BOUND = 1e-8
#: the burn-off example, rtol 1e-10
BOUND = 1e-6


@pytest.fixture(scope="module")
def crosscheck():
    """The script's module (RocketPy required)."""
    pytest.importorskip("rocketpy")
    spec = importlib.util.spec_from_file_location("rocketpy_crosscheck", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_rigid_flight_agrees_with_rocketpy(crosscheck):
    result = crosscheck.crosscheck(EXAMPLE)
    assert result["rigid_changes"] == []  # the example is rigid as written
    assert result["slenderflight"]["status"] == "impact"
    for key, diff in result["relative_difference"].items():
        assert diff < RIGID_BOUND, (
            key,
            diff,
            result["slenderflight"][key],
            result["rocketpy"][key],
        )


def test_joint_compliance_is_seen(crosscheck):
    """With a 1e9 N m/rad spring in place of the rigid joint the example differs by
    1.4e-9 (impact speed) to 3.8e-8 (apogee): the joint bends by M/K."""
    result = crosscheck.crosscheck(EXAMPLE, stiffness=1e9)
    assert result["rigid_changes"] == ["joint.rigid = False", "joint.stiffness = 1000000000.0"]
    assert RIGID_BOUND < max(result["relative_difference"].values()) < BOUND


def test_model_difference_is_seen(crosscheck):
    """RocketPy's Barrowman law and body-axis drag differ from slenderflight's strip model
    by 1.8e-4 (impact speed) to 4.9e-3 (apogee): the comparison sees a model difference."""
    result = crosscheck.crosscheck(EXAMPLE, aero="barrowman")
    assert max(result["relative_difference"].values()) > 100 * BOUND


def test_burn_off_agrees_with_rocketpy_given_slenderflight_terms(crosscheck):
    """RocketPy's integrator with slenderflight's variable-mass terms (its two bugs fixed,
    its internal flow replaced by slenderflight's momentum transfer and gas flow): the motor
    is the grain, the right-hand sides agree to round-off (measured 7.0e-10, 8.3e-13), the
    flights within BOUND. ``fixed`` + ``stand-thrust`` (RocketPy's ``m'' (r_noz - r_p)``
    alone taken out) is the same right-hand side."""
    rhs = crosscheck.rhs_check(BURN, crosscheck.EOM_LEVELS["slenderflight"])
    assert rhs["acceleration"] < 1e-8 and rhs["pitch_acceleration"] < 1e-10, rhs
    other = crosscheck.rhs_check(BURN, ("nozzle-gyration", "orientation", "stand-thrust"))
    assert other["acceleration"] < 1e-8 and other["pitch_acceleration"] < 1e-10, other
    result = crosscheck.crosscheck(BURN, eom="slenderflight")
    assert result["rigid_changes"] == []
    assert result["slenderflight"]["status"] == "impact"
    grain = result["properties"]["propellant"]
    assert grain["mass_kg"] == pytest.approx(30.0, rel=1e-12)  # the motor file's
    assert grain["radius_of_gyration_m"] == pytest.approx(1.5 / 12**0.5, rel=1e-9)
    check = result["rocketpy"]["mass_check"]  # measured: 3.0e-10, 2.2e-16 m, 3.7e-11
    assert check["mass"] < 1e-8 and check["centre_of_mass_m"] < 1e-9, check
    assert check["pitch_inertia"] < 1e-8, check
    for key, diff in result["relative_difference"].items():
        assert diff < BOUND, (key, diff, result["slenderflight"][key], result["rocketpy"][key])


def test_burn_off_model_differences_are_seen(crosscheck):
    """RocketPy's documented equations (``fixed``, its two bugs fixed) against
    slenderflight: the pitch equations agree (measured 8.3e-13), the translational ones
    differ by RocketPy's ``m'' (r_noz - r_p)`` (1.2e-3 of the largest acceleration), which
    moves the flight by 5.5e-6 (time of flight) to 2.5e-5 (apogee). slenderflight's
    equations before its gas flow (``PATCHES[:4]``, commit 0b6ad3c) moved the apogee by
    5.0e-2, RocketPy 1.13 as installed by 4.8e-2."""
    rhs = crosscheck.rhs_check(BURN, crosscheck.EOM_LEVELS["fixed"])
    assert rhs["pitch_acceleration"] < 1e-10 and rhs["acceleration"] > 1e-4, rhs
    fixed = max(crosscheck.crosscheck(BURN, eom="fixed")["relative_difference"].values())
    assert 10 * BOUND < fixed < 1e-4
    old = crosscheck.crosscheck(BURN, patches=crosscheck.PATCHES[:4])
    assert max(old["relative_difference"].values()) > 1e4 * BOUND
    shipped = crosscheck.crosscheck(BURN)
    assert max(shipped["relative_difference"].values()) > 1e4 * BOUND


def test_package_does_not_import_rocketpy():
    """RocketPy is an optional extra for the validation script only."""
    package = ROOT / "src" / "slenderflight"
    users = [
        str(path.relative_to(ROOT))
        for path in package.rglob("*.py")
        if "rocketpy" in path.read_text(encoding="utf-8")
    ]
    assert users == []
