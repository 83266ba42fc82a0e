"""Cross-check a rigid slenderflight flight against RocketPy.

Usage::

    pip install '.[crosscheck]'
    python validation/rocketpy_crosscheck.py validation/rigid_crosscheck.toml [--rtol 1e-10]
    python validation/rocketpy_crosscheck.py validation/burn_crosscheck.toml [--eom fixed]

The script loads a slenderflight case, makes it rigid, flies it with slenderflight and
builds and flies the equivalent rigid 6-DOF RocketPy model, then prints range, apogee,
time of flight and impact speed of both side by side with their relative differences and
the wall time of each. ``--rtol`` is the integration tolerance of both codes;
``--tolerance`` makes the exit status 1 when a relative difference exceeds it.
:func:`crosscheck` returns the comparison as a dictionary (the test
``tests/verification/test_rocketpy_crosscheck.py`` calls it).

**The rigid slenderflight flight.** Both sections get ``n_modes = 0`` (no bending) and the
joint is made rigid, ``joint.rigid = true``: the constraint ``theta2 = theta1``
(docs/model.md section 4), with no spring, freeplay or damper, so slenderflight integrates
the rigid body at rigid-body cost. ``stiffness`` (``--stiffness``) flies a spring of that
stiffness without freeplay instead, the stiff-joint limit, whose compliance (the joint
bends by M/K) shows in the comparison as 1/K (until 2026-12-15 the script used a 1e9
N m/rad spring). A case with a joint offset, an initial joint angle, a thrust
misalignment, a wind, gusts or Mach tables is refused (the rigid RocketPy model here has
no counterpart for them); every change made is listed in the result's ``rigid_changes``.
A ``[propellant]`` that burns off is flown with a RocketPy motor that burns the same way
("Burn-off" below).

**The RocketPy model** (slenderflight's ``X`` is RocketPy's east ``x``, ``Y`` its ``z``;
heading east, ``y = 0`` throughout):

* rigid-body properties from the assembled integrals (``model.arrays``; the dry vehicle's
  where there is a propellant), with the side
  signs ``s = (-1, +1)``: mass ``m = sum(mass)``, centre of mass
  ``x_cm = sum(s first_moment) / m`` forward of the joint, pitch inertia about it
  ``I = sum(second_moment) - m x_cm**2`` (the roll inertia, ``m r**2 / 2``, plays no part
  in planar flight); the rocket's coordinates ``tail_to_nose`` from the joint;
* aerodynamics, with the normal force per length ``1/2 rho U**2 S L(x) alpha(x)``
  (docs/model.md section 5): ``CN_alpha = sum(lift)`` on the reference area ``S`` (the
  rocket's radius is ``sqrt(S / pi)``), the centre of pressure
  ``x_cp = sum(s lift_moment) / CN_alpha`` from the joint, and the distribution's second
  moment about it, ``J_cp = sum(lift_inertia) - CN_alpha x_cp**2``, which adds to the
  pitch damping (``aero`` below);
* the thrust as a massless motor at the tail, along the axis (with a propellant, the
  ``GrainMotor`` of "Burn-off")
  (``slenderflight.propulsion.thrust_table(case)`` where that exists, else the case's
  thrust table ``case.thrust.table()`` where the case has one, a thrust curve, else
  ``thrust.force`` over ``[0, burn_time)``), flown as two RocketPy flights, the powered one
  to burn-out and the coast from its last state: RocketPy's thrust is on strictly inside
  the burn interval, so a single flight would see no thrust at ``t = 0``, its first
  evaluation, and would step across the thrust's end;
* constant gravity ``case.gravity``; no Earth rotation; no wind; the case's atmosphere as
  a ``custom_atmosphere`` whose pressure and temperature tables give exactly
  slenderflight's density table (``slenderflight.atmosphere.density_table``: density
  ``P / (R T)`` on the same points, linear between them; the ISA continued exponentially
  above 81 km as slenderflight does);
* the initial state of the centre of mass from the joint's, as ``initial_solution``;
* the zero-lift drag ``aerodynamics.drag_coefficient`` (see ``aero``).

slenderflight reports its reference point, the joint; RocketPy integrates the centre of
dry mass (the centre of mass without a propellant). The joint's track is rebuilt on
RocketPy's solution nodes (its position, velocity and, from RocketPy's own equations of
motion, acceleration at every node) and the apogee and the ground crossing are located on
cubic Hermite interpolants between the nodes, so that range, apogee, time of flight and
impact speed are the joint's in both codes. RocketPy's ground is put far below and its
flight ends a little after slenderflight's impact (``fly_rocketpy``), so that RocketPy's
own impact event, the centre of mass's, does not end it first.

**``aero``: three ways to put the aerodynamics into RocketPy** (the differences are those
measured on ``validation/rigid_crosscheck.toml``; ``validation/README.md`` has the tables):

``exact`` (the default, the closest match)
    Two normal-force point surfaces (subclasses of RocketPy's ``AeroSurface``) at
    ``x_cp -+ sqrt(J_cp / CN_alpha)`` with ``CN_alpha / 2`` each, so that the force, the
    moment and the pitch damping are those of the distribution (the strip loads of a rigid
    body are linear in x, so two points with its first three moments are exact), each with
    slenderflight's law: along the body normal, ``-1/2 rho S CN_i U V_n`` with U the axial
    and V_n the point's normal speed through the air; and a third surface at the joint
    with slenderflight's drag, ``-1/2 rho |V| V S C_D`` against the joint's air velocity.
    Differences 1e-11 to 1e-10 on the example (``validation/README.md``) at ``rtol``
    1e-10, falling with the tolerance (at most 4.4e-9 at 1e-8, 2.7e-13 at 1e-12):
    integration error. With a 1e9 N m/rad spring in place of the rigid joint they were
    1e-9 to 4e-8 at every tolerance, the joint's compliance, falling as 1/K (4e-11 at
    K = 1e12, which costs slenderflight 38 s against 2 ms rigid). With the ISA one model
    difference shows:
    RocketPy takes the density at the centre of mass's altitude for every surface,
    slenderflight at the joint's, a relative change of about ``x_cm sin(theta) / H`` in
    every aerodynamic force (3e-5 at 30 deg, with the density's scale height H of about
    10 km); 2e-6 in range on the example flown in the ISA.
``barrowman``
    The same two points with RocketPy's own Barrowman law (``AeroSurface`` with
    ``cl = CN_alpha * alpha``) and RocketPy's drag (``power_off_drag``). The normal force
    is ``1/2 rho V**2 S CN_alpha alpha`` where slenderflight's is
    ``1/2 rho V**2 S CN_alpha sin(alpha) cos(alpha)`` (a relative ``2 alpha**2 / 3``; 5e-6
    in range on the example without drag), and the drag acts along the body axis at the
    centre of mass instead of against the joint's velocity at the joint: slenderflight's
    drag has a normal component ``D sin(alpha)``, which at ``C_D = 0.3`` against
    ``CN_alpha = 1.1`` is a quarter of the normal force, and a moment about the centre of
    mass. That gives 1.5e-3 in range and 4.9e-3 in apogee.
``linear-generic``
    One ``LinearGenericSurface`` at ``x_cp`` with ``cL_alpha = CN_alpha`` and the
    distribution's extra damping as ``cm_q = -2 J_cp / d**2`` (without it, 2.2e-3 in range
    on the example without drag), RocketPy's drag. RocketPy rotates the generic surfaces'
    forces into body axes with the wrong sign of the angle of attack (RocketPy issue #932,
    open in 1.13): the lift points ``2 alpha`` off the stream normal, so besides the normal
    force ``1/2 rho V**2 S CN_alpha alpha cos(alpha)`` it has an axial component
    ``-1/2 rho V**2 S CN_alpha alpha sin(alpha)``, a drag of ``CN_alpha alpha**2``.
    slenderflight's strip force is along the body normal (docs/model.md section 8) with no
    axial component; a lift correctly normal to the stream would have the same axial
    component with the opposite sign (measured: range -1.73e-4 as shipped, +1.70e-4 with
    the rotation corrected, without drag), so for this comparison the bug changes the sign
    of the disagreement, not its size. With the drag as in ``barrowman``: 1.4e-3 in range.

So every difference above 1e-5 comes from a model difference of ``barrowman`` or
``linear-generic`` against slenderflight's strip model; ``exact`` removes them, and what
is left is integration error (constant density) or the density point (ISA).

The script uses RocketPy's ``standard`` equations of motion (``u_dot_generalized``, the
default), LSODA by default (``--solver``) with ``rtol`` and absolute tolerances of 1e-8 m
and m/s, 1e-13 on the quaternion and 1e-12 rad/s. (RocketPy's other 6-DOF equations,
``solid_propulsion``, set the angular rates to zero before using them, RocketPy PR #1195:
no aerodynamic damping.)

**Burn-off** (``validation/burn_crosscheck.toml``: the example on a made-up O motor,
``o13400.eng``, 57.1 kN s in 4.25 s, whose 30 kg grain over 0.9 ... 2.4 m aft of the
joint is 23 % of the vehicle at ignition; ``validation/README.md`` has the tables).

The grain is a :class:`GrainMotor`, RocketPy's ``GenericMotor``: a cylinder of propellant
of radius 0 and height ``sqrt(12) k`` (``k`` the grain's radius of gyration about its
centre from slenderflight's propellant integrals, ``L / sqrt(12)`` for the evenly spread
grain, so that its pitch inertia is ``m L**2 / 12``), centred on the grain, no dry mass,
nozzle (radius 0) at the tail. RocketPy burns it as slenderflight does (docs/model.md
section 6.1): its mass flow is ``-F m_p0 / I_total`` (``Motor.total_mass_flow_rate``, a
constant exhaust speed), the propellant's centre stays put and its inertia follows its
mass. The motor's tables are the thrust curve on points at most ``MOTOR_STEP`` = 5e-5 s
apart, held at its end values for a second beyond each end (as for the massless motor),
the total impulse the curve's, and the propellant mass exact on the table's points
(RocketPy's own, ``mass_table="rocketpy"``, integrates the mass flow on 100 points: a
polygon 1e-4 of the vehicle's mass off, 4.0e-5 in apogee). Against slenderflight's grain
over the burn (``mass_check``): mass 3e-10, centre of mass 2e-16 m, pitch inertia 4e-11.
The state RocketPy integrates is the centre of dry mass.

RocketPy's variable-mass terms (``u_dot_generalized``; its documentation's "Equations of
Motion v1"), with the centre of dry mass as origin, ``r_CM`` the centre of mass and
``r_noz`` the nozzle from it, ``m' = dm/dt < 0``, ``A`` and ``N_i`` the aerodynamic
forces::

    m (v' + w' x r_CM + w x (w x r_CM) + r_CM'' + 2 w x r_CM')
        = T - 2 m' r_CM' + 2 w x m' (r_noz - r_CM) + m'' (r_noz - r_CM) + A + sum N_i - m g
    I w' + m r_CM x v' = -w x (I w) + (m' S_noz - I') w - r_CM x m g + sum r_i x N_i

``I`` and ``I'`` about the centre of dry mass, ``S_noz`` the nozzle's gyration tensor
(``r_e**2 / 4 + l_noz**2`` across). ``(m' S_noz - I') w`` is the jet damping: for the grain
``-m_dot (l_noz**2 - l_p**2 - k**2) w``, the same as slenderflight's
``-(I_dot + m_dot l_e**2) theta_dot`` (moved to the centre of dry mass). Worked out for a
grain whose centre ``r_p`` stays put (``m r_CM' = m' (r_p - r_CM)``), with ``l = r_noz -
r_p`` (from the grain's centre to the nozzle) and ``a`` the acceleration of the body point
at the centre of mass, the translational equation is::

    m a = T + 2 m' w x l + m'' l + A + sum N_i - m g

and slenderflight's (docs/model.md section 6.1, the rigid vehicle: its gas flow
``T_gas = m_dot l . v_J`` gives the force ``-m_dot w x l`` at the joint and the moment
``m_dot l x v_J``, which cancels the burnt propellant's momentum moved from the grain to
the nozzle, ``m_dot (r_p - r_noz) x v``) is the same without ``m'' l``. Both have the
Coriolis force ``2 m' w x l`` of the gas streaming from the grain to the nozzle (half of it
from the internal flow, half from the burnt mass leaving the body at the grain with the
grain's velocity and being carried to the nozzle) and the same pitch equation. ``m'' l =
d(m_dot)/dt |l|`` along the axis, forward while the mass flow grows, is the rate of change
of the internal flow's relative momentum as the mass flow changes. slenderflight takes
its thrust ``F`` for a stand's, which holds it (a motor at rest pushes the stand with
``m_dot c`` plus its pressure thrust plus ``d(m_dot)/dt |l|``), and does not add it
again; RocketPy adds it to the thrust curve it is given, which is right for a ``T`` that
is the nozzle exit's momentum and pressure thrust and counts it twice for a stand's
curve (a motor file's). ``eom`` (``--eom``) chooses what RocketPy's equations
get, by levels of ``patches`` (``PATCHES``):

``shipped`` (the default)
    RocketPy 1.13 as installed. Two of its bugs bear on burn-off. (Its ``m r_CM''`` is
    there: the centre of mass's table comes out a cubic spline, not a linear one, whose
    second derivative would be 0.)
``fixed``: ``nozzle-gyration`` and ``orientation``
    ``nozzle-gyration`` (RocketPy PR #1188, merged after 1.13): ``S_noz`` has
    ``l_noz**2 / 4`` where the exit-plane integral gives ``l_noz**2``, so three quarters of
    the ``m_dot l**2`` jet damping is missing (here the jet damping is then negative); the
    patch puts in ``l_noz**2``. ``orientation`` (RocketPy issue #1186, PR #1196 open):
    ``com_to_cdm_function`` and ``nozzle_to_cdm`` run from the centre of mass and from the
    nozzle to the centre of dry mass, the equations want them from the centre of dry mass,
    and the code's two coupling terms (``w_dot = I_CM^-1 (T21 + T20 x r_CM)``,
    ``v_dot = K (T20 / m - r_CM x w_dot)``) have ``r_CM`` with the same sign where the
    documented block system has transposes. With a propellant aft of the centre of dry
    mass, the forces' moment about the centre of mass is taken about its mirror image
    (2 ``|r_CM|`` = 1.05 m off at ignition here) and the mass flow's Coriolis terms point
    the wrong way. The patch turns the two vectors round and makes the translational
    coupling ``+ r_CM x w_dot``, the documented equations. They differ from
    slenderflight's by ``m'' l`` alone.
``no-internal-flow``: ... and ``internal-flow``
    RocketPy's internal gas flow taken out: ``m' w x l + m'' l`` (a force at the centre
    of dry mass), its half of the Coriolis force and the ``m'' l``.
``slenderflight``: ... and ``momentum-transfer`` and ``gas-flow``
    slenderflight's variable-mass terms in place of RocketPy's internal flow: what
    slenderflight's equations have and RocketPy's without internal flow have not.
    ``momentum-transfer``: its burnt propellant's momentum, given back where it lay and
    taken away at the nozzle, is moved by ``r_p - r_noz``, a moment ``m_dot (r_p - r_noz)
    x v`` (``v`` the vehicle's velocity); ``gas-flow``: its gas flow ``T_gas`` (the force
    at the joint and the moment above), which cancels that moment and adds the other half
    of the Coriolis force. ``PATCHES[:4]``, without ``gas-flow``, are slenderflight's
    equations before commit 0b6ad3c, which depended on the frame (a vehicle drifting
    sideways in vacuum pitched while it burnt). ``fixed`` + ``stand-thrust`` (RocketPy's
    ``m'' l`` taken out alone) are the same equations as ``slenderflight`` by the other
    route: the right-hand sides agree to the last digit.

The flight-side patches are added to RocketPy's ``u_dot`` by ``VariableMassFlight`` and
solved for as RocketPy's documented equations solve (the orientation patch with them). At
``slenderflight`` RocketPy's right-hand side is slenderflight's to 7e-10 in acceleration
and 8e-13 in pitch acceleration (:func:`rhs_check`, at states of slenderflight's burn) and
the flights agree to 7e-8; at ``fixed`` the pitch accelerations agree to 8e-13 too and the
flights differ by 1.3e-5 in range and 2.5e-5 in apogee, the ``m'' l``:
``validation/README.md``.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.metadata
import math
import sys
import time
import warnings
from functools import cache, cached_property
from pathlib import Path

import numpy as np

from slenderflight.assembly import assemble
from slenderflight.atmosphere import density_table
from slenderflight.case import Case
from slenderflight.io import load_case
from slenderflight.simulation import simulate

#: RocketPy's ground [m] (far below: the joint's impact is found on RocketPy's nodes)
GROUND = -1.0e5
#: the ways of putting the aerodynamics into RocketPy (see the module docstring)
AERO_MODES = ("exact", "barrowman", "linear-generic")
#: quantities compared, as (key, label, unit)
QUANTITIES = (
    ("range_m", "range", "m"),
    ("max_height_m", "apogee (joint)", "m"),
    ("flight_time_s", "time of flight", "s"),
    ("impact_speed_m_s", "impact speed", "m/s"),
)
#: corrections to RocketPy's variable-mass equations of motion (module docstring,
#: "Burn-off"), in the order the ``eom`` levels add them
PATCHES = (
    "nozzle-gyration",
    "orientation",
    "internal-flow",
    "momentum-transfer",
    "gas-flow",
    "stand-thrust",
)
#: ``eom``: how RocketPy's equations of motion treat the mass that burns off. Two sets
#: of patches are no level: ``PATCHES[:4]``, slenderflight's equations before its gas
#: flow (commit 0b6ad3c), and ``fixed`` + ``stand-thrust``, the same equations as
#: ``slenderflight`` by another route
EOM_LEVELS = {
    "shipped": (),
    "fixed": PATCHES[:2],
    "no-internal-flow": PATCHES[:3],
    "slenderflight": PATCHES[:5],
}
#: the longest step [s] of the motor's tables in RocketPy (the thrust curve's own points
#: are among the table's points; the propellant mass is exact at each)
MOTOR_STEP = 5e-5
#: temperature [K] of the constant atmosphere's table (any value: the pressure is made
#: to give the density with it)
_TEMPERATURE = 288.15


# ----------------------------------------------------------------------------- the case
def rigid_case(case: Case, stiffness: float | None = None) -> tuple[Case, list[str]]:
    """The case with rigid sections and a rigid joint (``joint.rigid = true``, the
    constraint theta2 = theta1, docs/model.md section 4), and what changed; with
    ``stiffness`` a spring of that stiffness [N m/rad] without freeplay instead (the
    stiff-joint limit, for the joint's compliance).

    Raises ``ValueError`` for what the rigid RocketPy model cannot represent."""
    problems = []
    if case.joint.offset_deg != 0.0:
        problems.append("joint.offset_deg must be 0 (a rigid body has one axis)")
    if case.initial.joint_angle_deg != 0.0:
        problems.append("initial.joint_angle_deg must be 0")
    if case.thrust.misalignment_amplitude_deg != 0.0:
        problems.append("thrust.misalignment_amplitude_deg must be 0")
    if case.wind is not None:
        problems.append("no [wind] (the cross-check flies in still air)")
    if getattr(case, "gusts", None):
        problems.append("no [[gusts]]")
    aero = case.aerodynamics
    if aero.drag_mach is not None or aero.lift_mach_scale is not None:
        problems.append("no Mach tables (drag_mach, lift_mach_scale)")
    if problems:
        raise ValueError("the cross-check cannot fly this case: " + "; ".join(problems))
    changes: dict[str, object] = {}
    for j, section in enumerate(case.sections):
        if section.n_modes != 0:
            changes[f"sections.{j}.n_modes"] = 0
    joint = case.joint
    if stiffness is None:  # the constraint: no spring, no freeplay, no damper
        if not joint.rigid:
            changes["joint.rigid"] = True
            changes["joint.stiffness"] = None
            if joint.freeplay_total_deg != 0.0:
                changes["joint.freeplay_total_deg"] = 0.0
            if joint.damping != 0.0:  # a rigid joint does not move: the damper does nothing
                changes["joint.damping"] = 0.0
    else:
        if joint.rigid:
            changes["joint.rigid"] = False
        if joint.rigid or joint.stiffness != stiffness:
            changes["joint.stiffness"] = float(stiffness)
        if joint.freeplay_total_deg != 0.0:
            changes["joint.freeplay_total_deg"] = 0.0
    if case.initial.modal_displacement is not None:
        changes["initial.modal_displacement"] = None
    if case.initial.modal_velocity is not None:
        changes["initial.modal_velocity"] = None
    described = [f"{key} = {value!r}" for key, value in changes.items()]
    return (case.with_changes(**changes) if changes else case), described


def thrust_curve(case: Case) -> tuple[np.ndarray, np.ndarray] | None:
    """``(time [s], force [N])`` of the thrust from ignition, linear between the points and
    ending at the last, or None without thrust.

    ``slenderflight.propulsion.thrust_table(case)`` where that exists, else the case's own
    table (``case.thrust.table()``, thrust curves), else the constant ``thrust.force`` over
    ``[0, burn_time]``."""
    try:
        propulsion = importlib.import_module("slenderflight.propulsion")
    except ModuleNotFoundError:
        propulsion = None
    if propulsion is not None and hasattr(propulsion, "thrust_table"):
        t, f = propulsion.thrust_table(case)
    elif hasattr(case.thrust, "table"):
        t, f = case.thrust.table()
    elif case.thrust.force > 0.0 and case.thrust.burn_time > 0.0:
        t, f = [0.0, case.thrust.burn_time], [case.thrust.force] * 2
    else:
        return None
    t, f = np.asarray(t, dtype=float), np.asarray(f, dtype=float)
    if t.size < 2 or t[-1] <= 0.0 or not np.any(f > 0.0):
        return None
    return t, f


def rigid_properties(model) -> dict:
    """Mass, centre of mass, pitch inertia, CN_alpha, centre of pressure and the lift's
    second moment about it, from the model's assembled integrals (joint-referred, x
    forward)."""
    a = model.arrays
    side = np.asarray(a.side, dtype=float)
    mass = float(a.mass.sum())
    x_cm = float(side @ a.first_moment) / mass
    inertia = float(a.second_moment.sum()) - mass * x_cm**2
    cn_alpha = float(a.lift.sum())
    first = float(side @ a.lift_moment)
    second = float(a.lift_inertia.sum())
    x_cp = first / cn_alpha if cn_alpha != 0.0 else math.nan
    j_cp = second - cn_alpha * x_cp**2 if cn_alpha != 0.0 else math.nan
    case = model.case
    aero = case.aerodynamics
    return {
        "mass_kg": mass,
        "x_cm_m": x_cm,
        "pitch_inertia_kg_m2": inertia,
        "cn_alpha_per_rad": cn_alpha,
        "x_cp_m": x_cp,
        "lift_first_moment_m": first,
        "lift_second_moment_m2": second,
        "lift_second_moment_cp_m2": j_cp,
        "reference_area_m2": float(aero.reference_area),
        "drag_coefficient": float(aero.drag_coefficient),
        "aerodynamics": bool(aero.enabled),
        "tail_m": -float(case.sections[0].length),
        "nose_m": float(case.sections[1].length),
        "propellant": propellant_properties(model),
    }


def propellant_properties(model) -> dict | None:
    """The grain from the model's propellant integrals (joint-referred, x forward), or None
    without one: its mass, centre, radius of gyration about its centre (``L / sqrt(12)`` for
    the evenly spread grain of length L), the nozzle (the aft section's tail) and the
    total impulse it is burnt against. ``mass_kg`` etc. of :func:`rigid_properties` are
    then the dry vehicle's."""
    a, grain = model.arrays, model.case.propellant
    if grain is None:
        return None
    try:  # the assembled integrals (the grain as slenderflight integrates it)
        side = np.asarray(a.side, dtype=float)
        mass = float(np.sum(a.prop_mass))
        centre = float(side @ a.prop_first_moment) / mass
        gyration = math.sqrt(max(float(np.sum(a.prop_second_moment)) / mass - centre**2, 0.0))
    except AttributeError:  # the case's grain: evenly spread, in the aft section
        mass = float(grain.mass)
        centre = -0.5 * (grain.x_start + grain.x_end)
        gyration = (grain.x_end - grain.x_start) / math.sqrt(12.0)
    impulse = float(model.case.thrust.total_impulse)
    return {
        "mass_kg": mass,
        "centre_m": centre,
        "radius_of_gyration_m": gyration,
        "nozzle_m": -float(model.case.sections[0].length),
        "total_impulse_n_s": impulse,
        "exhaust_speed_m_s": impulse / mass,
    }


class Burn:
    """The propellant's history as slenderflight has it (docs/model.md section 6.1): burnt
    in proportion to the impulse of the linear thrust curve ``time, force``, so that
    ``m_p(t) = m_p0 (1 - I(t) / I_total)``, exact (piecewise quadratic). Continued beyond
    the curve with its end thrusts held (as the tables RocketPy is given)."""

    def __init__(self, time: np.ndarray, force: np.ndarray, mass: float):
        self.time = np.asarray(time, dtype=float)
        self.force_points = np.asarray(force, dtype=float)
        self.mass = float(mass)
        steps = 0.5 * (self.force_points[1:] + self.force_points[:-1]) * np.diff(self.time)
        self.impulse_points = np.concatenate([[0.0], np.cumsum(steps)])
        self.total_impulse = float(self.impulse_points[-1])
        self.slopes = np.diff(self.force_points) / np.diff(self.time)

    def _segment(self, t):
        """Index of the curve segment holding ``t`` (the left one at a point, so that
        burn-out sees the end of the curve) and its slope (0 beyond the curve)."""
        t = np.asarray(t, dtype=float)
        k = np.clip(np.searchsorted(self.time, t, side="left") - 1, 0, self.slopes.size - 1)
        inside = (t > self.time[0]) & (t <= self.time[-1])
        return k, np.where(inside, self.slopes[k], 0.0)

    def force(self, t):
        """Thrust [N], the end values held beyond the curve."""
        return np.interp(t, self.time, self.force_points)

    def impulse(self, t):
        """``I(t) = int_0^t F`` [N s], continued with the held end thrusts."""
        t = np.asarray(t, dtype=float)
        k, _ = self._segment(np.clip(t, self.time[0], self.time[-1]))
        tau = np.clip(t, self.time[0], self.time[-1]) - self.time[k]
        inside = self.impulse_points[k] + tau * (self.force_points[k] + 0.5 * self.slopes[k] * tau)
        before = (t - self.time[0]) * self.force_points[0]
        after = self.total_impulse + (t - self.time[-1]) * self.force_points[-1]
        return np.where(t < self.time[0], before, np.where(t > self.time[-1], after, inside))

    def propellant(self, t):
        """Propellant left [kg]."""
        return self.mass * (1.0 - self.impulse(t) / self.total_impulse)

    def flow(self, t):
        """Mass flow out of the nozzle [kg/s] (positive): ``m_p0 F / I_total``."""
        return self.mass * self.force(t) / self.total_impulse

    def flow_rate(self, t):
        """Its time derivative [kg/s^2]."""
        return self.mass * self._segment(t)[1] / self.total_impulse

    def grid(self, step: float) -> np.ndarray:
        """Points for RocketPy's tables over ``[start - 1, end + 1]``: the curve's points
        with at most ``step`` between them over the curve, one point beyond each end (the
        thrust is held there, so the tables are linear)."""
        pieces = [[self.time[0] - 1.0]]
        for t0, t1 in zip(self.time[:-1], self.time[1:], strict=True):
            n = max(1, math.ceil((t1 - t0) / step))
            pieces.append(np.linspace(t0, t1, n + 1)[:-1])
        pieces.append([self.time[-1], self.time[-1] + 1.0])
        return np.concatenate(pieces)


def lift_points(props: dict) -> list[tuple[float, float]]:
    """Positions (from the joint, forward) and normal-force slopes of point surfaces with
    the distribution's total, first and second moments: two at ``x_cp +- sqrt(J_cp/CN)``
    where that exists, otherwise three at the tail, the joint and the nose."""
    cn, m1, m2 = (
        props["cn_alpha_per_rad"],
        props["lift_first_moment_m"],
        props["lift_second_moment_m2"],
    )
    if cn == 0.0 and m1 == 0.0 and m2 == 0.0:
        return []
    if cn > 0.0 and props["lift_second_moment_cp_m2"] >= 0.0:
        x_cp, r = props["x_cp_m"], math.sqrt(props["lift_second_moment_cp_m2"] / cn)
        if r <= 1e-12 * max(1.0, abs(x_cp)):
            return [(x_cp, cn)]
        return [(x_cp - r, cn / 2.0), (x_cp + r, cn / 2.0)]
    xs = np.array([props["tail_m"], 0.0, props["nose_m"]])
    weights = np.linalg.solve(np.vstack([xs**0, xs, xs**2]), np.array([cn, m1, m2]))
    return [(float(x), float(w)) for x, w in zip(xs, weights, strict=True)]


# ----------------------------------------------------------------------- slenderflight
def fly_slenderflight(case: Case, rtol: float, atol: float) -> dict:
    """Fly the rigid case with slenderflight; the summary's compared quantities and the
    wall time of :func:`simulate` (the compiled kernels loaded beforehand)."""
    model = assemble(case)
    simulate(model, max_time=1e-3)  # load (or compile) the kernels outside the timing
    start = time.perf_counter()
    traj = simulate(model, rtol=rtol, atol=atol)
    wall = time.perf_counter() - start
    summary = traj.summary()
    out = {key: summary[key] for key, _, _ in QUANTITIES}
    out.update(
        status=summary["status"], wall_time_s=wall, rhs_evaluations=summary.get("rhs_evaluations")
    )
    if summary["status"] != "impact":
        raise RuntimeError(
            f"slenderflight flight ended with {summary['status']}: {summary['message']}"
        )
    return out


# ---------------------------------------------------------------------------- RocketPy
@cache
def _rocketpy():
    """The RocketPy module and the classes this script adds to it (imported on first use,
    so that ``--help`` works without RocketPy)."""
    try:
        rp = importlib.import_module("rocketpy")
    except ModuleNotFoundError as err:
        raise SystemExit(
            "error: RocketPy is not installed; install the extra: pip install '.[crosscheck]'"
        ) from err

    class NormalForcePoint(rp.AeroSurface):
        """A point surface whose force is along the body normal.

        ``law = "slenderflight"``: ``-1/2 rho S CN U V_n`` (docs/model.md section 5, with
        ``U`` the axial and ``V_n`` the normal speed of the point through the air);
        ``law = "barrowman"``: RocketPy's own ``AeroSurface`` law with
        ``cl = CN alpha``."""

        def __init__(self, name, reference_area, cn_alpha, law):
            radius = math.sqrt(reference_area / math.pi)
            super().__init__(name, reference_area, 2.0 * radius)
            self.rocket_radius = radius
            self.cn_alpha = cn_alpha
            self.law = law
            self.evaluate_lift_coefficient()
            self.evaluate_center_of_pressure()

        def evaluate_center_of_pressure(self):
            self.cpx = self.cpy = self.cpz = 0.0
            self.cp = (0.0, 0.0, 0.0)

        def evaluate_lift_coefficient(self):
            cn = self.cn_alpha
            self.clalpha = rp.Function(lambda mach: cn, "Mach", "Cl alpha")
            self.cl = rp.Function(lambda alpha, mach: cn * alpha, ["Alpha", "Mach"], "Cl")

        def evaluate_geometrical_parameters(self):
            pass

        def info(self):
            print(f"{self.name}: normal-force slope {self.cn_alpha:.6g} /rad ({self.law})")

        def all_info(self):
            self.info()

        def compute_forces_and_moments(
            self, stream_velocity, stream_speed, stream_mach, rho, cp, *args
        ):
            if self.law != "slenderflight":
                return super().compute_forces_and_moments(
                    stream_velocity, stream_speed, stream_mach, rho, cp, *args
                )
            sx, sy, sz = stream_velocity  # the air's velocity relative to the point
            k = -0.5 * rho * self.reference_area * self.cn_alpha * sz
            r1, r2 = k * sx, k * sy
            cpz = cp[2]
            return r1, r2, 0.0, -cpz * r2, cpz * r1, 0.0

    class JointDrag(rp.AeroSurface):
        """slenderflight's zero-lift drag: ``1/2 rho |V| V S C_D`` against the point's
        velocity through the air, applied at the point (the joint)."""

        def __init__(self, reference_area, drag_coefficient):
            radius = math.sqrt(reference_area / math.pi)
            super().__init__("joint drag", reference_area, 2.0 * radius)
            self.rocket_radius = radius
            self.drag_coefficient = drag_coefficient
            self.evaluate_lift_coefficient()
            self.evaluate_center_of_pressure()

        def evaluate_center_of_pressure(self):
            self.cpx = self.cpy = self.cpz = 0.0
            self.cp = (0.0, 0.0, 0.0)

        def evaluate_lift_coefficient(self):
            self.clalpha = rp.Function(lambda mach: 0.0, "Mach", "Cl alpha")
            self.cl = rp.Function(lambda alpha, mach: 0.0, ["Alpha", "Mach"], "Cl")

        def evaluate_geometrical_parameters(self):
            pass

        def info(self):
            print(f"{self.name}: C_D {self.drag_coefficient:.6g}")

        def all_info(self):
            self.info()

        def compute_forces_and_moments(
            self, stream_velocity, stream_speed, stream_mach, rho, cp, *args
        ):
            k = 0.5 * rho * self.reference_area * self.drag_coefficient * stream_speed
            r1, r2, r3 = (k * v for v in stream_velocity)
            cpx, cpy, cpz = cp
            return (r1, r2, r3, cpy * r3 - cpz * r2, cpz * r1 - cpx * r3, cpx * r2 - cpy * r1)

    class ThrustOnlyMotor(rp.EmptyMotor):
        """A massless motor with a thrust curve: slenderflight's vehicle has a constant
        mass. ``thrust`` is a ``(time, force)`` table; ``burn_time`` a ``(start, end)``
        pair."""

        def __init__(self, thrust, burn_time):
            rp.Motor.__init__(
                self,
                thrust_source=thrust,
                dry_inertia=(0, 0, 0),
                nozzle_radius=0,
                center_of_dry_mass_position=0,
                dry_mass=0,
                nozzle_position=0,
                burn_time=burn_time,
                reshape_thrust_curve=False,
                interpolation_method="linear",
                coordinate_system_orientation="nozzle_to_combustion_chamber",
                reference_pressure=None,
            )
            # no mass, as EmptyMotor
            zero = rp.Function(0)
            self.propellant_mass = self.total_mass = self.total_mass_flow_rate = zero
            self.center_of_mass = zero
            self.I_11 = self.I_22 = self.I_33 = self.I_12 = self.I_13 = self.I_23 = zero

    from rocketpy.mathutils.function import funcify_method

    class GrainMotor(rp.GenericMotor):
        """slenderflight's grain as RocketPy's ``GenericMotor``: a cylinder of propellant
        of radius 0 and height ``grain_length`` (pitch inertia ``m L**2 / 12`` about its
        centre, as the evenly spread grain's) centred ``chamber_position`` ahead of the
        nozzle, no dry mass, burnt by RocketPy's own mass flow ``-F m_p0 / I_total``.

        ``burn`` (a :class:`Burn`) gives the thrust table: its curve on points at most
        ``step`` apart over ``[start - 1, end + 1]``, the end thrusts held beyond the
        curve (see ``fly_rocketpy``). Two of RocketPy's defaults are replaced, as data,
        not as equations: the total impulse is the curve's (RocketPy would integrate the
        table over the whole burn interval, the held ends included) and the propellant
        mass is on the table's points, exact at each, where RocketPy integrates its mass
        flow on 100 points (``integral_function``), a polygon 4e-4 of the propellant off
        the piecewise quadratic burn at its worst here (``own_mass_table`` keeps it)."""

        def __init__(
            self,
            burn: Burn,
            grain_length: float,
            chamber_position: float,
            step: float,
            own_mass_table: bool = False,
        ):
            self._burn = burn
            self._grid = burn.grid(step)
            self._own_mass_table = own_mass_table
            super().__init__(
                thrust_source=np.column_stack([self._grid, burn.force(self._grid)]),
                burn_time=(float(self._grid[0]), float(self._grid[-1])),
                chamber_radius=0.0,
                chamber_height=grain_length,
                chamber_position=chamber_position,
                propellant_initial_mass=burn.mass,
                nozzle_radius=0.0,
                dry_mass=0.0,
                center_of_dry_mass_position=chamber_position,
                dry_inertia=(0.0, 0.0, 0.0),
                nozzle_position=0.0,
                interpolation_method="linear",
                coordinate_system_orientation="nozzle_to_combustion_chamber",
            )

        @cached_property
        def total_impulse(self):
            return self._burn.total_impulse

        @funcify_method("Time (s)", "Propellant mass (kg)")
        def propellant_mass(self):
            if self._own_mass_table:  # RocketPy's: Motor.propellant_mass
                return self.total_mass_flow_rate.integral_function() + self.propellant_initial_mass
            return rp.Function(
                np.column_stack([self._grid, self._burn.propellant(self._grid)]),
                interpolation="linear",
                extrapolation="natural",
            )

    class VariableMassFlight(rp.Flight):
        """RocketPy's ``Flight`` whose equations of motion (``u_dot_generalized``) get
        ``corrections(t, u, u_dot)`` added (``_corrections``); without them RocketPy's own.
        """

        def __init__(self, *args, corrections=None, **kwargs):
            self._corrections = corrections
            super().__init__(*args, **kwargs)

        def u_dot_generalized(self, t, u, post_processing=False):
            u_dot = super().u_dot_generalized(t, u, post_processing)
            if self._corrections is None:
                return u_dot
            return self._corrections(t, u, u_dot)

    return rp, NormalForcePoint, JointDrag, ThrustOnlyMotor, GrainMotor, VariableMassFlight


def _patch_rocket(rocket, burn: Burn, props: dict, patches) -> None:
    """Apply the rocket-side ``patches`` (module docstring, "Burn-off") to a RocketPy rocket
    with a :class:`GrainMotor`, after it is built: ``nozzle-gyration`` (RocketPy PR #1188)
    and ``orientation`` (RocketPy issue #1186; the flight side is in :func:`_corrections`)."""
    from rocketpy.mathutils.vector_matrix import Matrix

    if "nozzle-gyration" in patches:
        s33 = 0.5 * rocket.motor.nozzle_radius**2
        s11 = 0.5 * s33 + rocket.nozzle_to_cdm**2
        rocket.nozzle_gyration_tensor = Matrix([[s11, 0, 0], [0, s11, 0], [0, 0, s33]])
    if "orientation" in patches:
        rocket.com_to_cdm_function = -1.0 * rocket.com_to_cdm_function
        rocket.nozzle_to_cdm = -rocket.nozzle_to_cdm


def _mass_check(rocket, burn: Burn, props: dict, samples: int = 401) -> dict:
    """Largest differences over the burn between the RocketPy rocket's mass, centre of mass
    and pitch inertia about it (its ``total_mass``, ``center_of_mass``, ``I_11`` about the
    centre of dry mass, shifted) and slenderflight's grain (:class:`Burn`, the dry vehicle
    of ``props``): relative for the mass and the inertia, in metres for the centre."""
    grain = props["propellant"]
    cdm, dry_mass, dry_inertia = props["x_cm_m"], props["mass_kg"], props["pitch_inertia_kg_m2"]
    worst = {"mass": 0.0, "centre_of_mass_m": 0.0, "pitch_inertia": 0.0}
    for t in np.linspace(burn.time[0], burn.time[-1], samples):
        m_p = float(burn.propellant(t))
        mass = dry_mass + m_p
        centre = (dry_mass * cdm + m_p * grain["centre_m"]) / mass
        inertia = (
            dry_inertia
            + dry_mass * (cdm - centre) ** 2
            + m_p * (grain["radius_of_gyration_m"] ** 2 + (grain["centre_m"] - centre) ** 2)
        )
        theirs_mass = float(rocket.total_mass(t))
        theirs_centre = float(rocket.center_of_mass(t))
        theirs_inertia = float(rocket.I_11(t)) - theirs_mass * (theirs_centre - cdm) ** 2
        worst["mass"] = max(worst["mass"], abs(theirs_mass / mass - 1.0))
        worst["centre_of_mass_m"] = max(worst["centre_of_mass_m"], abs(theirs_centre - centre))
        worst["pitch_inertia"] = max(worst["pitch_inertia"], abs(theirs_inertia / inertia - 1.0))
    return worst


def _corrections(burn: Burn, props: dict, patches):
    """The flight-side ``patches`` as a correction of RocketPy's ``u_dot`` (module
    docstring, "Burn-off"), or None. ``orientation``: RocketPy's translational equation
    ``v_dot = K (T20 / m - r_CM x w_dot)`` becomes ``K (T20 / m + r_CM x w_dot)``, the
    documented one, once ``r_CM`` runs from the centre of dry mass to the centre of mass
    (:func:`_patch_rocket` turns it round). With ``l = r_n - r_p`` (from the grain's
    centre to the nozzle) and ``m' = -m_dot``: ``internal-flow`` takes out RocketPy's
    internal gas flow, ``m' w x l + m'' l``; ``momentum-transfer`` adds the moment
    ``m_dot (r_p - r_n) x v`` of slenderflight's burnt propellant moved from the grain to
    the nozzle; ``gas-flow`` adds slenderflight's gas flow, the rigid vehicle's terms of
    ``T_gas = m_dot l . v_J`` (``v_J`` the joint's velocity): the force ``-m_dot w x l``
    at the joint and the moment ``m_dot l x v_J`` about it; ``stand-thrust`` takes out
    RocketPy's ``m'' l`` alone. All are added to RocketPy's force (at the centre of dry
    mass) and moment (about it) and solved for as RocketPy's documented equations do."""
    orientation = "orientation" in patches
    internal, transfer = "internal-flow" in patches, "momentum-transfer" in patches
    gas, stand = "gas-flow" in patches, "stand-thrust" in patches
    if not (orientation or internal or transfer or gas or stand):
        return None
    if not orientation:
        raise ValueError(f"the patches {PATCHES[2:]} need orientation")
    grain = props["propellant"]
    cdm, dry_mass = props["x_cm_m"], props["mass_kg"]
    r_p = np.array([0.0, 0.0, grain["centre_m"] - cdm])
    r_n = np.array([0.0, 0.0, grain["nozzle_m"] - cdm])
    r_j = np.array([0.0, 0.0, -cdm])  # the joint
    gyration2 = grain["radius_of_gyration_m"] ** 2
    dry_inertia = props["pitch_inertia_kg_m2"]

    def correct(t, u, u_dot):
        u = np.asarray(u, dtype=float)
        out = np.array(u_dot, dtype=float)
        m_p = float(burn.propellant(t))
        flow, flow_rate = float(burn.flow(t)), float(burn.flow_rate(t))
        mass = dry_mass + m_p
        d = r_p * (m_p / mass)  # from the centre of dry mass to the centre of mass
        rot = _body_to_inertial(u[None, 6:10])[0]
        w = u[10:13]
        velocity = rot.T @ u[3:6]  # the centre of dry mass's, in body axes
        # RocketPy's own w_dot, with the coupling's sign flipped in v_dot
        w_dot = out[10:13].copy()
        v_dot = 2.0 * (rot @ np.cross(d, w_dot))
        force = np.zeros(3)
        moment = np.zeros(3)
        if internal:  # RocketPy's m' w x (r_n - r_p) + m'' (r_n - r_p), with m' = -flow
            force += flow * np.cross(w, r_n - r_p) + flow_rate * (r_n - r_p)
        if transfer:
            moment += flow * np.cross(r_p - r_n, velocity)
        if gas:  # slenderflight's: -m_dot w x (r_n - r_p) at the joint, m_dot d x v_J
            gas_force = -flow * np.cross(w, r_n - r_p)
            joint_velocity = velocity + np.cross(w, r_j)
            force += gas_force
            moment += flow * np.cross(r_n - r_p, joint_velocity) + np.cross(r_j, gas_force)
        if stand:  # RocketPy's m'' (r_n - r_p), with m'' = -flow_rate
            force += flow_rate * (r_n - r_p)
        if internal or transfer or gas or stand:
            transverse = (
                dry_inertia + dry_mass * d[2] ** 2 + m_p * (gyration2 + (r_p[2] - d[2]) ** 2)
            )
            extra = (moment + np.cross(force, d)) / transverse
            extra[2] = 0.0  # axial vectors: no roll
            w_dot += extra
            v_dot += rot @ (force / mass + np.cross(d, extra))
        out[3:6] += v_dot
        out[10:13] = w_dot
        return out.tolist()

    return correct


def rocketpy_version() -> str:
    """The installed RocketPy's version."""
    return importlib.metadata.version("rocketpy")


def _environment(case: Case, ground: float):
    """RocketPy environment: constant gravity, the case's density table, no wind, no
    Earth rotation, the ground at ``ground`` (below sea level: see the module docstring)."""
    rp = _rocketpy()[0]
    env = rp.Environment(gravity=case.gravity, latitude=0.0, longitude=0.0, elevation=ground)
    altitude, density, scale_height = density_table(case.aerodynamics)
    altitude, density = np.asarray(altitude, float), np.asarray(density, float)
    if case.aerodynamics.atmosphere == "constant":
        altitude = np.array([ground - 1.0e3, 1.0e6])
        density = np.full(2, density[0])
        temperature = np.array([_TEMPERATURE, _TEMPERATURE - 100.0])
    else:  # continue the table as slenderflight does: exponentially above its top
        from ambiance import Atmosphere

        extra = np.arange(altitude[-1] + 250.0, 2.0e5 + 1.0, 250.0)
        density = np.concatenate(
            [density, density[-1] * np.exp(-(extra - altitude[-1]) / scale_height)]
        )
        temperature = np.asarray(
            Atmosphere(np.concatenate([altitude, np.full(extra.size, altitude[-1])])).temperature,
            dtype=float,
        )
        altitude = np.concatenate([altitude, extra])
    # the pressure follows from the density: RocketPy's density is P / (R T) on the
    # same points, linear between them (a decreasing pressure keeps its barometric
    # height, the inverse, well defined)
    pressure = density * env.air_gas_constant * temperature
    env.set_atmospheric_model(
        type="custom_atmosphere",
        pressure=np.column_stack([altitude, pressure]).tolist(),
        temperature=np.column_stack([altitude, temperature]).tolist(),
        wind_u=0.0,
        wind_v=0.0,
    )
    env.earth_rotation_vector = [0.0, 0.0, 0.0]
    return env


def _rocket(props: dict, aero: str, motor, patches=(), burn: Burn | None = None):
    """The rigid RocketPy rocket: coordinates ``tail_to_nose`` from the joint; the
    rocket-side ``patches`` applied once it is built (a :class:`GrainMotor` only)."""
    rocket = _rocket_body(props, aero, motor)
    if burn is not None and motor is not None and patches:
        _patch_rocket(rocket, burn, props, patches)
    return rocket


def _rocket_body(props: dict, aero: str, motor):
    """:func:`_rocket` before the patches."""
    rp, normal_point, joint_drag = _rocketpy()[:3]
    area = props["reference_area_m2"]
    radius = math.sqrt(area / math.pi)
    cd = props["drag_coefficient"] if props["aerodynamics"] else 0.0
    native_drag = cd if aero != "exact" else 0.0
    mass, inertia = props["mass_kg"], props["pitch_inertia_kg_m2"]
    rocket = rp.Rocket(
        radius=radius,
        mass=mass,
        inertia=(inertia, inertia, 0.5 * mass * radius**2),
        power_off_drag=native_drag,
        power_on_drag=native_drag,
        center_of_mass_without_motor=props["x_cm_m"],
        coordinate_system_orientation="tail_to_nose",
    )
    if motor is not None:
        rocket.add_motor(motor, position=props["tail_m"])
    if not props["aerodynamics"]:
        return rocket
    if aero in ("exact", "barrowman"):
        law = "slenderflight" if aero == "exact" else "barrowman"
        points = lift_points(props)
        surfaces = [normal_point(f"lift {i}", area, w, law) for i, (_, w) in enumerate(points)]
        if surfaces:
            rocket.add_surfaces(surfaces, [x for x, _ in points])
        if aero == "exact" and cd > 0.0:
            rocket.add_surfaces(joint_drag(area, cd), 0.0)
    elif aero == "linear-generic":
        cn, x_cp = props["cn_alpha_per_rad"], props["x_cp_m"]
        if cn != 0.0:
            diameter = 2.0 * radius
            surface = rp.LinearGenericSurface(
                reference_area=area,
                reference_length=diameter,
                coefficients={
                    "cL_alpha": _constant(cn),
                    "cm_q": _constant(-2.0 * props["lift_second_moment_cp_m2"] / diameter**2),
                },
                name="lift",
            )
            rocket.add_surfaces(surface, x_cp)
    else:
        raise ValueError(f"aero must be one of {AERO_MODES}, not {aero!r}")
    return rocket


def _constant(value: float):
    """A coefficient of RocketPy's generic surfaces: ``value`` whatever its seven
    arguments."""

    def coefficient(alpha, beta, mach, reynolds, pitch_rate, yaw_rate, roll_rate):
        return value

    return coefficient


def _attitude(theta: float) -> tuple[float, float, float, float]:
    """Quaternion (scalar first) of the body axes e1 = north (the pitch axis, a positive
    rate about it is nose down), e2 = the upward normal, e3 = the nose at pitch
    ``theta`` in the east-up plane."""
    c, s = math.cos(theta), math.sin(theta)
    k = np.array([[0.0, -s, c], [1.0, 0.0, 0.0], [0.0, c, s]])  # columns e1, e2, e3
    # Shepperd's method: from the largest of w, x, y, z
    trace = np.trace(k)
    big = int(np.argmax([trace, k[0, 0], k[1, 1], k[2, 2]]))
    if big == 0:
        r = math.sqrt(1.0 + trace)
        q = [
            r / 2,
            (k[2, 1] - k[1, 2]) / (2 * r),
            (k[0, 2] - k[2, 0]) / (2 * r),
            (k[1, 0] - k[0, 1]) / (2 * r),
        ]
    else:
        i, j, m = big - 1, big % 3, (big + 1) % 3
        r = math.sqrt(1.0 + k[i, i] - k[j, j] - k[m, m])
        q = [0.0] * 4
        q[0] = (k[m, j] - k[j, m]) / (2 * r)
        q[1 + i] = r / 2
        q[1 + j] = (k[j, i] + k[i, j]) / (2 * r)
        q[1 + m] = (k[m, i] + k[i, m]) / (2 * r)
    q = np.array(q)
    return tuple(float(v) for v in q / np.linalg.norm(q))


def _body_to_inertial(q: np.ndarray) -> np.ndarray:
    """RocketPy's transformation matrix (body to inertial) of quaternions ``q`` (n, 4)."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def _joint_track(flights, offset: float):
    """Times, positions, velocities and accelerations of the joint at every solution node
    of ``flights`` (the joint sits ``offset`` behind the centre of mass, along the axis)."""
    times, pos, vel, acc = [], [], [], []
    b = np.array([0.0, 0.0, -offset])
    for k, flight in enumerate(flights):
        sol = np.asarray(flight.solution, dtype=float)
        if k > 0:
            sol = sol[1:]  # the first node repeats the previous flight's last one
        t, u = sol[:, 0], sol[:, 1:]
        du = np.array(
            [flight.u_dot_generalized(ti, ui) for ti, ui in zip(t, u, strict=True)], dtype=float
        )
        rot = _body_to_inertial(u[:, 6:10])
        w, wd = u[:, 10:13], du[:, 10:13]
        wb = np.cross(w, b)
        times.append(t)
        pos.append(u[:, 0:3] + np.einsum("nij,j->ni", rot, b))
        vel.append(u[:, 3:6] + np.einsum("nij,nj->ni", rot, wb))
        acc.append(du[:, 3:6] + np.einsum("nij,nj->ni", rot, np.cross(wd, b) + np.cross(w, wb)))
    return (np.concatenate(times), np.concatenate(pos), np.concatenate(vel), np.concatenate(acc))


def _hermite(t0, t1, y0, d0, y1, d1):
    """Coefficients (highest first) of the cubic through ``y0, y1`` with slopes ``d0, d1``
    on ``[t0, t1]``, in ``s = t - t0``."""
    h = t1 - t0
    c3 = (2.0 * (y0 - y1) + h * (d0 + d1)) / h**3
    c2 = (3.0 * (y1 - y0) - h * (2.0 * d0 + d1)) / h**2
    return np.array([c3, c2, d0, y0])


def _joint_summary(t, p, v, a) -> dict:
    """Range, apogee, time of flight and impact speed of the joint from its nodes."""
    z, vz = p[:, 2], v[:, 2]
    best = float(z.max())
    for i in np.flatnonzero((vz[:-1] > 0.0) & (vz[1:] <= 0.0)):
        c = _hermite(t[i], t[i + 1], z[i], vz[i], z[i + 1], vz[i + 1])
        for s in np.roots(np.polyder(c)):
            if abs(s.imag) < 1e-12 and 0.0 <= s.real <= t[i + 1] - t[i]:
                best = max(best, float(np.polyval(c, s.real)))
    below = np.flatnonzero((z[:-1] > 0.0) & (z[1:] <= 0.0))
    if below.size == 0:
        raise RuntimeError("the RocketPy flight ended before the joint reached the ground")
    i = int(below[-1])
    h = t[i + 1] - t[i]
    c = _hermite(t[i], t[i + 1], z[i], vz[i], z[i + 1], vz[i + 1])
    roots = [r.real for r in np.roots(c) if abs(r.imag) < 1e-9 and -1e-12 <= r.real <= h + 1e-12]
    s = min(roots, key=lambda r: abs(np.polyval(c, r)))
    x = np.polyval(_hermite(t[i], t[i + 1], p[i, 0], v[i, 0], p[i + 1, 0], v[i + 1, 0]), s)
    speed = [
        np.polyval(_hermite(t[i], t[i + 1], v[i, k], a[i, k], v[i + 1, k], a[i + 1, k]), s)
        for k in range(3)
    ]
    return {
        "range_m": float(x),
        "max_height_m": best,
        "flight_time_s": float(t[i] + s),
        "impact_speed_m_s": float(np.linalg.norm(speed)),
    }


def fly_rocketpy(
    case: Case,
    props: dict,
    aero: str,
    rtol: float,
    solver: str,
    end_time: float,
    patches=(),
    motor_step: float = MOTOR_STEP,
    mass_table: str = "exact",
) -> dict:
    """Build and fly the rigid RocketPy model of ``case`` up to ``end_time`` (past the
    joint's ground impact); the joint's compared quantities and the wall time (building
    the model and both flights).

    RocketPy's ground is put far below (``GROUND``), so that RocketPy's own impact event,
    which is the centre of mass's, never ends the flight: the joint may reach ``Y = 0``
    after the centre of mass, and RocketPy's impact root finder (Cardano's formula on a
    cubic Hermite step) fails when the step's cubic term vanishes, as on a flight without
    aerodynamics."""
    rp, _, _, thrust_motor, grain_motor, flight_class = _rocketpy()
    start = time.perf_counter()
    init = case.initial
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", module=r"rocketpy(\.|$)")
        env = _environment(case, ground=GROUND)
    gamma, theta, rate = math.radians(init.launch_angle_deg), init.pitch_rad, init.pitch_rate
    offset = props["x_cm_m"]
    e3 = np.array([math.cos(theta), 0.0, math.sin(theta)])
    n = np.array([-math.sin(theta), 0.0, math.cos(theta)])
    position = np.array([0.0, 0.0, init.altitude]) + offset * e3
    velocity = init.speed * np.array([math.cos(gamma), 0.0, math.sin(gamma)]) + rate * offset * n
    # body rate about e1 (north): a nose-up pitch rate is negative
    state = [0.0, *position, *velocity, *_attitude(theta), -rate, 0.0, 0.0]
    atol = [1e-8] * 6 + [1e-13] * 4 + [1e-12] * 3
    options = dict(
        rail_length=1.0,
        rtol=rtol,
        atol=atol,
        ode_solver=solver,
        max_time_step=np.inf,
        time_overshoot=True,
    )
    curve = thrust_curve(case)
    flights = []
    mass_check = None
    with warnings.catch_warnings():
        # RocketPy's notes on the coast flight's missing motor and the like
        warnings.filterwarnings("ignore", module=r"rocketpy(\.|$)")
        if curve is not None and curve[0][-1] > 0.0:
            t_curve, f_curve = curve
            burn_out = float(t_curve[-1])
            # held at its end values beyond the curve, so that both ends of each step
            # see the thrust; the powered flight ends exactly at burn-out
            table = np.column_stack(
                [
                    np.concatenate([[t_curve[0] - 1.0], t_curve, [burn_out + 1.0]]),
                    np.concatenate([[f_curve[0]], f_curve, [f_curve[-1]]]),
                ]
            )
            grain = props.get("propellant")
            if grain is None:
                motor = thrust_motor(table.tolist(), (t_curve[0] - 1.0, burn_out + 1.0))
                burn = None
                rocket = _rocket(props, aero, motor)
            else:
                # the same held table, on points at most motor_step apart, and the grain
                burn = Burn(t_curve, f_curve, grain["mass_kg"])
                motor = grain_motor(
                    burn,
                    grain_length=math.sqrt(12.0) * grain["radius_of_gyration_m"],
                    chamber_position=grain["centre_m"] - grain["nozzle_m"],
                    step=motor_step,
                    own_mass_table=mass_table == "rocketpy",
                )
                rocket = _rocket(props, aero, motor, patches, burn)
                mass_check = _mass_check(rocket, burn, props)
            flights.append(
                flight_class(
                    rocket=rocket,
                    environment=env,
                    initial_solution=state,
                    max_time=min(burn_out, end_time),
                    name="powered",
                    corrections=_corrections(burn, props, patches) if burn else None,
                    **options,
                )
            )
            state = flights[-1]
        if not flights or flights[-1].t_final < end_time:
            flights.append(
                rp.Flight(
                    rocket=_rocket(props, aero, None),
                    environment=env,
                    initial_solution=state,
                    max_time=end_time,
                    name="coast",
                    **options,
                )
            )
        t, p, v, a = _joint_track(flights, offset)
    out = _joint_summary(t, p, v, a)
    out["wall_time_s"] = time.perf_counter() - start
    out["steps"] = int(t.size - 1)
    out["mass_check"] = mass_check
    return out


# ------------------------------------------------------------ right-hand sides compared
def rhs_check(case: Case | str | Path, patches=(), samples: int = 9) -> dict:
    """RocketPy's equations of motion (with ``patches``) against slenderflight's at states
    of slenderflight's powered flight of the rigid ``case`` (which has a propellant).

    At ``samples`` times over the burn, slenderflight's rigid-body accelerations (its mass
    matrix and forces with the two pitch rows added, as its rigid joint does) and
    RocketPy's ``u_dot`` at the same state give the centre of dry mass's acceleration and
    the pitch acceleration. Returns the largest differences, relative to the largest of
    each (``acceleration``, ``pitch_acceleration``), and the times."""
    from slenderflight.dynamics import mass_matrix_and_forces

    rp, _, _, _, grain_motor, flight_class = _rocketpy()
    if not isinstance(case, Case):
        case = load_case(case)
    case, _ = rigid_case(case)
    model = assemble(case)
    props = rigid_properties(model)
    grain = props["propellant"]
    if grain is None:
        raise ValueError("rhs_check needs a case with a [propellant]")
    t_curve, f_curve = thrust_curve(case)
    burn = Burn(t_curve, f_curve, grain["mass_kg"])
    traj = simulate(model, rtol=1e-10, atol=1e-12, max_time=float(t_curve[-1]))
    times, states = np.asarray(traj.t), np.asarray(traj.y)
    if states.shape[0] != times.size:
        states = states.T
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", module=r"rocketpy(\.|$)")
        motor = grain_motor(
            burn,
            grain_length=math.sqrt(12.0) * grain["radius_of_gyration_m"],
            chamber_position=grain["centre_m"] - grain["nozzle_m"],
            step=MOTOR_STEP,
        )
        theta = case.initial.pitch_rad
        start = [0.0, 0.0, 0.0, 0.0, math.cos(theta), 0.0, math.sin(theta)]
        flight = flight_class(
            rocket=_rocket(props, "exact", motor, patches, burn),
            environment=_environment(case, ground=GROUND),
            initial_solution=[*start, *_attitude(theta), 0.0, 0.0, 0.0],
            max_time=1e-6,
            rail_length=1.0,
            corrections=_corrections(burn, props, patches),
        )
    rigid = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1]], dtype=float)
    b = props["x_cm_m"]
    ours, theirs, at = [], [], []
    for t_k in np.linspace(0.02, 0.98, samples) * t_curve[-1]:
        i = int(np.argmin(np.abs(times - t_k)))
        t, y = float(times[i]), states[i].copy()
        y[3], y[7] = y[2], y[6]  # one pitch angle and rate
        mass, force = mass_matrix_and_forces(t, y, 1.0, model.arrays)
        mass = np.tril(mass) + np.tril(mass, -1).T
        acc = np.linalg.solve(rigid.T @ mass @ rigid, rigid.T @ force)
        th, rate = y[2], y[6]
        e, n = np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)])
        position, velocity = y[:2] + b * e, y[4:6] + rate * b * n
        u = [position[0], 0.0, position[1], velocity[0], 0.0, velocity[1]]
        u_dot = flight.u_dot_generalized(t, [*u, *_attitude(th), -rate, 0.0, 0.0])
        ours.append([*(acc[:2] + acc[2] * b * n - rate**2 * b * e), acc[2]])
        theirs.append([u_dot[3], u_dot[5], -u_dot[10]])
        at.append(t)
    ours, theirs = np.array(ours), np.array(theirs)
    diff = np.abs(theirs - ours)
    return {
        "acceleration": float(diff[:, :2].max() / np.abs(ours[:, :2]).max()),
        "pitch_acceleration": float(diff[:, 2].max() / np.abs(ours[:, 2]).max()),
        "times_s": at,
    }


# ------------------------------------------------------------------------- comparison
def crosscheck(
    case: Case | str | Path,
    *,
    aero: str = "exact",
    rtol: float = 1e-10,
    atol: float = 1e-12,
    solver: str = "LSODA",
    eom: str = "shipped",
    patches=None,
    motor_step: float = MOTOR_STEP,
    mass_table: str = "exact",
    stiffness: float | None = None,
) -> dict:
    """Fly ``case`` (a :class:`Case` or a case file) rigid with slenderflight and RocketPy.

    Returns a dictionary: ``case``, ``aero``, ``rtol``, ``rocketpy_version``,
    ``rigid_changes`` (what was changed to make the case rigid), ``properties`` (the rigid
    body and its aerodynamics), ``slenderflight`` and ``rocketpy`` (range, apogee, time of
    flight and impact speed of the joint, the wall time of each), and
    ``relative_difference`` (``|rocketpy - slenderflight| / |slenderflight|`` per
    quantity). ``rtol`` is the integration tolerance of both codes; ``atol``
    slenderflight's (RocketPy's is set per state component). slenderflight's joint is
    rigid (``joint.rigid``); ``stiffness`` [N m/rad] makes it a spring of that stiffness
    instead (:func:`rigid_case`).

    With a ``[propellant]``: ``eom`` (``EOM_LEVELS``) or an explicit tuple of ``patches``
    (``PATCHES``) chooses what RocketPy's variable-mass equations get (module docstring,
    "Burn-off"); ``motor_step`` is the longest step of the motor's tables [s] and
    ``mass_table`` ``"exact"`` or ``"rocketpy"`` the propellant mass's (:class:`GrainMotor`);
    the result has ``eom`` (``"custom"`` for patches that are no level), ``patches`` and, in
    ``rocketpy``, ``mass_check`` (:func:`_mass_check`). Without one, nothing burns off and
    the patches are not applied."""
    if mass_table not in ("exact", "rocketpy"):
        raise ValueError(f"mass_table must be 'exact' or 'rocketpy', not {mass_table!r}")
    if aero not in AERO_MODES:
        raise ValueError(f"aero must be one of {AERO_MODES}, not {aero!r}")
    if eom not in EOM_LEVELS:
        raise ValueError(f"eom must be one of {tuple(EOM_LEVELS)}, not {eom!r}")
    patches = EOM_LEVELS[eom] if patches is None else tuple(patches)
    unknown = [name for name in patches if name not in PATCHES]
    if unknown:
        raise ValueError(f"unknown patches {unknown}: they are {PATCHES}")
    _rocketpy()  # before the flights: RocketPy is there
    if not isinstance(case, Case):
        case = load_case(case)
    case, changes = rigid_case(case, stiffness)
    model = assemble(case)
    props = rigid_properties(model)
    ours = fly_slenderflight(case, rtol, atol)
    # RocketPy flies until a little after slenderflight's impact (see fly_rocketpy)
    end_time = 1.05 * ours["flight_time_s"] + 1.0
    if props["propellant"] is None:
        patches = ()  # nothing burns off: RocketPy's variable-mass terms are all zero
    theirs = fly_rocketpy(
        case, props, aero, rtol, solver, end_time, patches, motor_step, mass_table
    )
    diff = {
        key: abs(theirs[key] - ours[key]) / abs(ours[key]) if ours[key] else math.inf
        for key, _, _ in QUANTITIES
    }
    return {
        "case": case.name,
        "aero": aero,
        "rtol": rtol,
        "solver": solver,
        "eom": eom if patches == EOM_LEVELS[eom] else "custom",
        "patches": list(patches),
        "rocketpy_version": rocketpy_version(),
        "rigid_changes": changes,
        "properties": props,
        "slenderflight": ours,
        "rocketpy": theirs,
        "relative_difference": diff,
    }


def format_result(result: dict) -> str:
    """The comparison as a text table."""
    ours, theirs, diff = result["slenderflight"], result["rocketpy"], result["relative_difference"]
    props = result["properties"]
    grain = props.get("propellant")
    lines = [
        f"case {result['case']!r}: rigid, aero = {result['aero']}, rtol = {result['rtol']:g}, "
        f"RocketPy {result['rocketpy_version']} ({result['solver']})",
        "rigid: "
        + (
            ", ".join(result["rigid_changes"])
            if result["rigid_changes"]
            else "the case as given (n_modes = 0, a rigid joint)"
        ),
        f"{'dry mass' if grain else 'mass'} {props['mass_kg']:.6g} kg, centre of mass "
        f"{props['x_cm_m']:+.6g} m, pitch inertia {props['pitch_inertia_kg_m2']:.6g} kg m^2, "
        f"CN_alpha {props['cn_alpha_per_rad']:.6g} /rad, centre of pressure "
        f"{props['x_cp_m']:+.6g} m (from the joint, forward)",
    ]
    if grain:
        check = result["rocketpy"].get("mass_check") or {}
        lines += [
            f"propellant {grain['mass_kg']:.6g} kg, centre {grain['centre_m']:+.6g} m, radius "
            f"of gyration {grain['radius_of_gyration_m']:.6g} m, nozzle "
            f"{grain['nozzle_m']:+.6g} m, burnt against {grain['total_impulse_n_s']:.6g} N s "
            f"(exhaust speed {grain['exhaust_speed_m_s']:.6g} m/s)",
            f"RocketPy's equations of motion: {result['eom']}"
            + (f" (patches: {', '.join(result['patches'])})" if result["patches"] else "")
            + (
                "; its motor against slenderflight's grain over the burn: mass "
                f"{check['mass']:.1e}, centre of mass {check['centre_of_mass_m']:.1e} m, pitch "
                f"inertia {check['pitch_inertia']:.1e} (largest relative differences)"
                if check
                else ""
            ),
        ]
    lines += [
        "",
        f"{'quantity':<18}{'slenderflight':>18}{'RocketPy':>18}{'rel. difference':>17}",
    ]
    for key, label, unit in QUANTITIES:
        lines.append(
            f"{label + ' [' + unit + ']':<18}{ours[key]:>18.9g}{theirs[key]:>18.9g}"
            f"{diff[key]:>17.2e}"
        )
    lines.append(f"{'wall time [s]':<18}{ours['wall_time_s']:>18.3f}{theirs['wall_time_s']:>18.3f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Command line: print the comparison; exit 1 when a relative difference exceeds
    ``--tolerance``."""
    parser = argparse.ArgumentParser(
        description="Fly a slenderflight case rigid with slenderflight and RocketPy and "
        "compare range, apogee, time of flight and impact speed."
    )
    parser.add_argument("case", help="slenderflight case file (TOML)")
    parser.add_argument(
        "--rtol",
        type=float,
        default=1e-10,
        help="integration tolerance of both codes (default 1e-10)",
    )
    parser.add_argument(
        "--atol",
        type=float,
        default=1e-12,
        help="slenderflight's absolute tolerance (default 1e-12)",
    )
    parser.add_argument(
        "--aero",
        choices=AERO_MODES,
        default="exact",
        help="how the aerodynamics go into RocketPy (default exact; see the script's docstring)",
    )
    parser.add_argument("--solver", default="LSODA", help="RocketPy's ode_solver (default LSODA)")
    parser.add_argument(
        "--eom",
        choices=tuple(EOM_LEVELS),
        default="shipped",
        help="RocketPy's variable-mass equations of motion: as installed (default), with its "
        "two known bugs fixed, also without its internal gas flow, or with slenderflight's "
        "variable-mass terms in place of that flow (a case with a [propellant]; see the "
        "script's docstring)",
    )
    parser.add_argument(
        "--motor-step",
        type=float,
        default=MOTOR_STEP,
        help=f"longest step of RocketPy's motor tables [s] (default {MOTOR_STEP:g})",
    )
    parser.add_argument(
        "--mass-table",
        choices=("exact", "rocketpy"),
        default="exact",
        help="the propellant mass on the motor table's points (exact, default) or RocketPy's "
        "own (its mass flow integrated on 100 points)",
    )
    parser.add_argument(
        "--stiffness",
        type=float,
        default=None,
        help="slenderflight's joint as a spring of this stiffness [N m/rad] instead of rigid "
        "(joint.rigid = true, the default)",
    )
    parser.add_argument(
        "--tolerance",
        type=float,
        default=None,
        help="exit 1 when a relative difference exceeds this",
    )
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    args = parser.parse_args(argv)
    try:
        result = crosscheck(
            args.case,
            aero=args.aero,
            rtol=args.rtol,
            atol=args.atol,
            solver=args.solver,
            eom=args.eom,
            motor_step=args.motor_step,
            mass_table=args.mass_table,
            stiffness=args.stiffness,
        )
    except (ValueError, RuntimeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.json:
        import json

        print(json.dumps(result, indent=2))
    else:
        print(format_result(result))
    if args.tolerance is not None:
        worst = max(result["relative_difference"].values())
        if worst > args.tolerance:
            print(
                f"largest relative difference {worst:.2e} exceeds {args.tolerance:g}",
                file=sys.stderr,
            )
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
