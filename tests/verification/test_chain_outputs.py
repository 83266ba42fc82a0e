"""A chain flown by ``simulate`` and its outputs per joint and per section.

References, each independent of what it checks:

* the flight kernel called directly (``chain_flight.fly_chain``, the path of
  ``test_chain_switching.py`` and ``test_chain_energy.py``): the same switches at the same
  times, joint by joint;
* the joints' laws evaluated from each sample's own deflection and rate (the stored
  regions of a law whose region is a function of the state);
* the clamp point of section 3 written out from the kinematics of docs/model.md section 11,
  ``P_3 = R + s_2 L_2 e_2 + u_2(L) n_2``, and differentiated along the motion by the complex
  step (exact to round-off): the velocity the outputs' angles of attack use;
* the mechanical energy (``test_chain_energy.py``): a conservative chain's summary keeps it.

The two-section outputs are the regression baselines' and the golden files' (unchanged
names and values; ``tests/regression``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from chain_flight import fly_chain, uniform_sections, vacuum_case

from slenderflight import simulate
from slenderflight.assembly import assemble_chain, joint_direction
from slenderflight.joints import registry
from slenderflight.kinematics import clamp_velocities

pytestmark = pytest.mark.numerics

SECTIONS = [(1.3, 9.0, 3.0e5), (0.9, 6.0, 2.0e5), (1.1, 4.0, 1.5e5)]
JOINTS = [
    {"stiffness": 6.0e5, "freeplay_total_deg": 2.0},
    {"stiffness": 4.0e5, "freeplay_total_deg": 1.5, "offset_deg": 0.3},
]
T_END, RATE = 0.05, 2e3


def _chain(n_modes: int = 2):
    case = vacuum_case(n_modes)
    case = case.model_copy(update={"thrust": case.thrust.model_copy(update={"force": 0.0})})
    assert case.thrust.burn_end == 0.0  # coasting, as fly_chain flies
    freeplay = registry.law_named("freeplay").fields
    joints = tuple(freeplay(**j) for j in JOINTS)
    return assemble_chain(case, uniform_sections(SECTIONS, n_modes), joints)


def _kicked(model):
    """At rest, 1 km up, but for the joints turning: joint 1 at 3 rad/s, joint 2 at -1.5."""
    nd = model.layout.n_dof
    y0 = np.zeros(2 * nd)
    y0[1] = 1000.0
    y0[nd + 3] = 3.0
    y0[nd + 4] = 3.0 - 1.5
    return y0


@pytest.fixture(scope="module")
def flown():
    model = _chain()
    y0 = _kicked(model)
    traj = simulate(
        model, y0=y0, max_time=T_END, sample_rate=RATE, rtol=1e-11, atol=1e-13, method="DOP853"
    )
    return model, y0, traj


def test_simulate_switches_as_the_kernel_does(flown):
    """The contact events of ``simulate`` are the kernel's, joint by joint, at the same
    times (1e-12 s: the same arithmetic, entered again at its pauses), and the summary counts
    them per joint and in all."""
    model, y0, traj = flown
    direct = fly_chain(model, y0, T_END, rate=RATE, rtol=1e-11, atol=1e-13)
    contacts = [e for e in traj.events if e.kind == "contact"]
    assert len(contacts) == len(direct.switches) > 6
    for event, (t, joint, region) in zip(contacts, direct.switches, strict=True):
        assert abs(event.t - t) < 1e-12
        assert (event.joint, event.region) == (joint, region)
        assert event.detail.startswith(f"joint {joint + 1}: ")
    s = traj.summary()
    assert s["joint_switches"] == len(contacts)
    for k in range(2):
        assert s[f"joint{k + 1}_switches"] == sum(e.joint == k for e in contacts) >= 3
    np.testing.assert_allclose(traj.y[-1], direct.y[-1], rtol=0, atol=1e-9)


def test_regions_and_histories_per_joint(flown):
    """Every sample's region of each joint is its law's region from that sample's own
    deflection; the angle histories are ``c_k . q``; the region times of each joint add up
    to the flight time."""
    model, _, traj = flown
    p, nd = model.arrays, model.layout.n_dof
    d = traj.derived()
    assert traj.regions.shape == (traj.t.size, 2)
    s = traj.summary()
    for k in range(2):
        c = joint_direction(p, k)
        angle = traj.y[:, :nd] @ c
        np.testing.assert_allclose(d[f"joint{k + 1}_angle"], angle, rtol=0, atol=1e-15)
        np.testing.assert_allclose(d[f"joint{k + 1}_rate"], traj.y[:, nd:] @ c, atol=1e-13)
        half = math.radians(JOINTS[k]["freeplay_total_deg"]) / 2
        delta = angle - p.joint_offsets[k]
        inside = np.abs(delta) < half * (1 - 1e-6)
        outside = np.abs(delta) > half * (1 + 1e-6)
        assert np.all(traj.regions[inside, k] == 0)
        assert np.all(traj.regions[outside, k] == np.sign(delta[outside]))
        total = sum(s[f"time_joint{k + 1}_{side}_s"] for side in ("lower", "slack", "upper"))
        assert total == pytest.approx(T_END, abs=1e-12)
        assert s[f"final_joint{k + 1}_angle_deg"] == pytest.approx(math.degrees(angle[-1]))
        assert s[f"final_joint{k + 1}_region"] in ("lower", "slack", "upper")
        # the spring's moment on a stop, K (|delta| - half) sign(delta) (it enters the
        # equations as f -= M c_k: it opposes the deflection)
        k_spring = JOINTS[k]["stiffness"]
        moment = k_spring * (np.abs(delta) - half) * np.sign(delta)
        on = outside & (traj.regions[:, k] != 0)
        np.testing.assert_allclose(
            d[f"joint{k + 1}_moment"][on], moment[on], rtol=1e-9, atol=1e-9 * k_spring * half
        )
    assert "joint_angle" not in d and "final_joint_region" not in s
    assert s["final_pitch_forward_deg"] == pytest.approx(math.degrees(traj.y[-1, 4]))
    for j in (1, 2, 3):
        assert f"angle_of_attack{j}" in d and f"tip_deflection{j}" in d
        assert f"max_angle_of_attack{j}_deg" in s  # None in vacuum
        assert s[f"max_angle_of_attack{j}_deg"] is None


def test_clamp_velocity_of_an_outboard_section():
    """Section 3's clamp point's velocity against the complex-step derivative of its
    position ``R + s_2 L_2 e_2 + u_2(L) n_2`` along the motion, at random states (1e-13
    relative)."""
    model = _chain(2)
    p, lay = model.arrays, model.layout
    nd = lay.n_dof
    rng = np.random.default_rng(4)

    def clamp3(q):
        th = q[3]
        e = np.array([np.cos(th), np.sin(th)])
        n = np.array([-np.sin(th), np.cos(th)])
        u = q[lay.eta(1)] @ p.tip_phi[1, : p.n_modes[1]]
        return q[:2] + p.side[1] * p.length[1] * e + u * n

    h = 1e-30
    for _ in range(5):
        y = rng.normal(0.0, 1.0, 2 * nd)
        y[nd : nd + 2] += (200.0, 30.0)
        exact = clamp3(y[:nd] + 1j * h * y[nd:]).imag / h
        got = clamp_velocities(p, lay, y[None, :])
        np.testing.assert_allclose([got[2][0][0], got[2][1][0]], exact, rtol=1e-13)
        for j in (0, 1):  # sections 1 and 2: the reference point's
            assert (got[j][0][0], got[j][1][0]) == (y[nd], y[nd + 1])


def test_the_netcdf_of_a_chain(flown):
    """Each joint's region and histories and each section's pitch and modes have their own
    variables, with units and long names that name the joint or the section."""
    _, _, traj = flown
    ds = traj.to_xarray()
    for k in (1, 2):
        assert ds[f"joint{k}_region"].attrs["long_name"] == f"joint {k} contact region"
        assert ds[f"joint{k}_angle"].attrs["units"] == "rad"
        assert f"joint {k}" in ds[f"joint{k}_moment"].attrs["long_name"]
    assert "contact_region" not in ds
    assert ds["theta3"].attrs["long_name"] == "pitch angle of section 3 (nose)"
    assert ds["eta2_1"].attrs["long_name"].startswith("modal coordinate 1 of section 2")
    assert ds["angle_of_attack3"].attrs["long_name"].startswith("angle of attack of section 3")
    assert ds.attrs["joint2_switches"] == traj.summary()["joint2_switches"]


def test_a_chain_needs_its_initial_state_and_the_compiled_backend():
    """Refusals, each naming what to give: no y0 for a chain (the case's initial conditions
    are of two sections), the SciPy reference (one joint), a y0 of the wrong size."""
    model = _chain(0)
    with pytest.raises(ValueError, match="y0"):
        simulate(model, max_time=0.01)
    y0 = _kicked(model)
    with pytest.raises(Exception, match='backend = "compiled"'):
        simulate(model, y0=y0, backend="scipy", max_time=0.01)
    with pytest.raises(ValueError, match=f"{y0.size} entries"):
        simulate(model, y0=y0[:-1], max_time=0.01)


def test_the_eigen_analysis_refuses_a_chain():
    """``linearize`` and ``structural_modes`` are of one joint (a chain's joint arrays are
    not replaced by one linear spring: they would be read past their end)."""
    from slenderflight.case import CaseError
    from slenderflight.linearize import linearize, structural_modes

    model = _chain(0)
    for call in (lambda: linearize(model, 100.0), lambda: structural_modes(model)):
        with pytest.raises(CaseError, match="joints: the eigen-analysis is of a vehicle with one"):
            call()
