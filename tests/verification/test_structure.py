"""Component mode synthesis of the assembled structure at rest.

With equal sections and a very stiff joint the vehicle is one free-free beam of length
2L; its elastic frequencies (beta L = 4.730041, 7.853205; Blevins Table 8-1, free-free)
must be approached as cantilever modes are added.
"""

from __future__ import annotations

import numpy as np

from conftest import make_model, structural_frequencies

FREE_FREE_BETA_L = np.array([4.730041, 7.853205])


def _free_free_errors(n_modes: int) -> np.ndarray:
    model = make_model(
        n_modes,
        joint={"stiffness": 1e10, "freeplay_total_deg": 0.0},
        aerodynamics={"enabled": False},
        gravity=0.0,
    )
    d = model.case.model_dump()
    d["sections"][1]["mass_per_length"] = d["sections"][0]["mass_per_length"]
    from slenderflight import assemble, case_from_dict

    model = assemble(case_from_dict(d))
    total = 2 * model.case.sections[0].length
    m = float(model.case.sections[0].mass_per_length)
    ei = float(model.case.sections[0].bending_stiffness)
    exact = FREE_FREE_BETA_L**2 * np.sqrt(ei / (m * total**4))
    omega = structural_frequencies(model)
    elastic = omega[omega > 1.0][:2]
    return (elastic - exact) / exact


def test_three_rigid_body_modes():
    """At rest the free structure has exactly three zero frequencies (X, Y, pitch)."""
    omega = structural_frequencies(
        make_model(
            2, joint={"freeplay_total_deg": 0.0}, aerodynamics={"enabled": False}, gravity=0.0
        )
    )
    assert np.sum(omega < 1e-3) == 3


def test_free_free_convergence():
    """Errors fall monotonically with mode count, to < 2e-5 at four modes per section."""
    errors = np.array([np.abs(_free_free_errors(n)) for n in (1, 2, 3, 4)])
    assert np.all(np.diff(errors[:, 0]) < 0), errors
    assert np.all(np.diff(errors[:, 1]) < 0), errors
    assert errors[-1].max() < 2e-5, errors
    assert errors[0, 1] > 0.1  # one mode is far from converged: the test can tell


def test_top_frequency_grows_with_modes():
    """The joint-rotation mode of the cantilever basis stiffens as modes are added (it sets
    the explicit step limit): paper data, 223.428, 1615.266, 4253.276 rad/s for 0, 1, 2 modes.

    The frequencies are fixed by the model (the central-difference stiffness is exact for
    the linear restoring forces up to round-off, ~eps / h = 2e-10 relative); the reference
    values are rounded to 7 digits (<= 2.2e-6 relative), so rtol 2e-5 has a margin of 9
    over that rounding and of ~1e5 over round-off. (The earlier reference 223.8 was 1.7e-3
    off, against a bound of 2e-3.)"""
    tops = [
        structural_frequencies(
            make_model(
                n, joint={"freeplay_total_deg": 0.0}, aerodynamics={"enabled": False}, gravity=0.0
            )
        ).max()
        for n in (0, 1, 2)
    ]
    np.testing.assert_allclose(tops, [223.428, 1615.266, 4253.276], rtol=2e-5)
