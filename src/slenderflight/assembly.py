"""assemble(case) -> Model: modes, inertia and aerodynamic integrals, packed as arrays.

This is the costly step, done once per case. Everything the right-hand side needs is packed
into :class:`ModelArrays`, a NamedTuple of NumPy arrays and floats that the compiled
dynamics read directly (no Python objects or look-ups in the hot path).

Integrals (paper Eqs. 10-13 and Table 3), for section j with distance ``x`` from the joint,
mass ``dm = m(x) dx`` and lift slope ``L(x) = L_alpha(x)``:

=================  ==========================================  =========================
field              definition                                  paper symbol
=================  ==========================================  =========================
``mass``           int dm                                      m_j
``first_moment``   int x dm                                    G_j
``second_moment``  int x^2 dm                                  I_oj
``modal_inertia``  int phi_i dm                                I_ji
``modal_moment``   int x phi_i dm                              I_jai
``modal_mass``     int phi_i phi_k dm                          M_ji (diagonal)
``modal_stiff``    int EI phi_i'' phi_k'' dx                   M_ji Omega_ji^2
``lift``           int L dx                                    L_aj
``lift_moment``    int x L dx                                  M_aj
``lift_inertia``   int x^2 L dx                                J_aj
``lift_phi``       int L phi_i dx                              P_i^j
``lift_x_phi``     int x L phi_i dx                            Q_i^j
``lift_slope``     int L phi_i' dx                             R_i^j
``lift_x_slope``   int x L phi_i' dx                           S_i^j
``lift_phi_phi``   int L phi_i phi_k dx                        t_ik^j
``lift_phi_slope`` int L phi_i phi_k' dx                       u_ik^j
=================  ==========================================  =========================
"""

from __future__ import annotations

from collections.abc import MutableMapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from slenderflight.atmosphere import density_table, sound_speed_table
from slenderflight.case import Case, CaseError, Propellant, Section
from slenderflight.joints import registry
from slenderflight.joints.interface import JointLaw
from slenderflight.joints.law import N_SLIDER
from slenderflight.joints.piecewise import linear_table
from slenderflight.modes import SectionModes, section_modes, tip_loaded_modes
from slenderflight.propulsion import running_impulse
from slenderflight.quadrature import composite_gauss, quadrature_grid
from slenderflight.state import StateLayout

#: Side of each section relative to its clamp: the aft section at -x (clamped at its
#: forward end, at the reference point), every other section at +x (clamped at its aft end).
SECTION_SIDE = (-1.0, 1.0)
#: Section whose free end carries the thrust (the tail of the aft section).
THRUST_SECTION = 0


class ModelArrays(NamedTuple):
    """Flat numeric description of a vehicle, read by the compiled dynamics.

    Per-section arrays have a leading axis of length N (the sections, tail to nose); modal
    arrays are padded to ``n_max`` modes, of which the first ``n_modes[j]`` are used.
    Per-joint arrays have a leading axis of length N - 1 (joint k joins sections k and
    k + 1); the laws' tables and parameters are zero-padded to the largest.
    """

    n_modes: np.ndarray  # (N,) int64
    side: np.ndarray  # (N,) -1 the aft section, +1 the others
    length: np.ndarray
    mass: np.ndarray
    first_moment: np.ndarray
    second_moment: np.ndarray
    modal_inertia: np.ndarray  # (2, n_max)
    modal_moment: np.ndarray
    modal_mass: np.ndarray  # (2, n_max, n_max)
    modal_stiff: np.ndarray
    modal_damp: np.ndarray
    tip_phi: np.ndarray  # (2, n_max)
    tip_slope: np.ndarray
    lift: np.ndarray  # (2,)
    lift_moment: np.ndarray
    lift_inertia: np.ndarray
    lift_phi: np.ndarray  # (2, n_max)
    lift_x_phi: np.ndarray
    lift_slope: np.ndarray
    lift_x_slope: np.ndarray
    lift_phi_phi: np.ndarray  # (2, n_max, n_max)
    lift_phi_slope: np.ndarray
    gravity: float
    reference_area: float
    drag_mach: np.ndarray  # (n,) Mach points of the zero-lift drag (one point: constant)
    drag_cd: np.ndarray  # (1, n) CD on S there
    drag_on: float  # 1 when some CD is positive
    lift_mach: np.ndarray  # (m,) Mach points of the lift-slope factors
    lift_scale: np.ndarray  # (2, m) factor on each section's lift slopes
    mach_on: float  # 1 when a load depends on the Mach number
    sound_altitude: np.ndarray  # speed of sound table [m], [m/s]
    sound_speed: np.ndarray
    wind_altitude: np.ndarray  # horizontal wind towards +X by altitude [m], [m/s]
    wind_speed: np.ndarray
    wind_on: float  # 1 when a wind is given
    gusts: np.ndarray  # (5, g) discrete 1 - cos gusts: rows GUST_* (start, length ...)
    gust_on: float  # 1 when gusts are given
    strips: np.ndarray  # (2, 2, s) strips for the gust loads: [0] x [m], [1] weight x lift
    strip_phi: np.ndarray  # (2, n_max, s) mode shapes there
    aero_on: float
    joint_kinds: np.ndarray  # (J,) int64 each joint law's id (joints.registry)
    joint_tables: np.ndarray  # (J, rows, columns) each law's table (its module's pack)
    joint_parameters: np.ndarray  # (J, entries) each law's parameters (its module's pack)
    joint_offsets: np.ndarray  # (J,) each joint's neutral angle [rad]
    joint_dampings: np.ndarray  # (J,) each joint's viscous damping [N m s/rad]
    thrust_table: np.ndarray  # (3, k) the thrust curve: time [s], force [N], impulse [N s]
    total_impulse: float
    prop_on: float  # 1 with a propellant that burns off
    prop_scalars: np.ndarray  # (3, 2) the whole grain's mass, first and second moment
    prop_modal: np.ndarray  # (2, 2, n_max) its modal inertia [0] and modal moment [1]
    prop_modal_mass: np.ndarray  # (2, n_max, n_max)
    gas_flow: np.ndarray  # (4, n_max) the burnt gas's flow to the nozzle: A, B, C; W0 at [3, 0]
    gas_flow_d: np.ndarray  # (n_max, n_max) its D_ik
    misalignment_amplitude: float
    misalignment_frequency: float
    atmosphere_altitude: np.ndarray
    atmosphere_density: np.ndarray
    atmosphere_scale_height: float
    #: one float per joint law: the kernels' signatures change with the laws
    #: (joints.registry.law_token)
    law_token: tuple

    # the packed arrays by name, for Python code (the compiled dynamics index them)
    @property
    def n_sections(self) -> int:
        return int(self.n_modes.size)

    @property
    def n_joints(self) -> int:
        return int(self.n_modes.size) - 1

    def joint_law(self, k: int) -> tuple[int, np.ndarray, np.ndarray]:
        """``(kind, table, parameters)`` of joint ``k``'s law."""
        return int(self.joint_kinds[k]), self.joint_tables[k], self.joint_parameters[k]

    @property
    def thrust_time(self) -> np.ndarray:
        return self.thrust_table[0]

    @property
    def thrust_force(self) -> np.ndarray:
        return self.thrust_table[1]

    @property
    def prop_mass(self) -> np.ndarray:
        return self.prop_scalars[0]

    @property
    def prop_first_moment(self) -> np.ndarray:
        return self.prop_scalars[1]

    @property
    def prop_second_moment(self) -> np.ndarray:
        return self.prop_scalars[2]

    @property
    def prop_modal_inertia(self) -> np.ndarray:
        return self.prop_modal[0]

    @property
    def prop_modal_moment(self) -> np.ndarray:
        return self.prop_modal[1]


@dataclass(frozen=True)
class Model:
    """An assembled vehicle: the validated case, its modes, layout and numeric arrays, and
    the validated fields of its joints (tail to nose; the case's one joint for two
    sections)."""

    case: Case
    modes: tuple[SectionModes, ...]
    layout: StateLayout
    arrays: ModelArrays
    joints: tuple = ()

    def law(self, k: int = 0) -> JointLaw:
        """The law of joint ``k`` (0: the joint nearest the tail)."""
        return registry.law_of_joint(self.joints[k])

    @property
    def burn_time(self) -> float:
        """Thrust duration [s] (0 when there is no thrust)."""
        return self.case.thrust.burn_end


@dataclass(frozen=True)
class SectionIntegrals:
    """The integrals of one section (see the module docstring for definitions)."""

    mass: float
    first_moment: float
    second_moment: float
    modal_inertia: np.ndarray
    modal_moment: np.ndarray
    modal_mass: np.ndarray
    modal_stiff: np.ndarray
    lift: float
    lift_moment: float
    lift_inertia: float
    lift_phi: np.ndarray
    lift_x_phi: np.ndarray
    lift_slope: np.ndarray
    lift_x_slope: np.ndarray
    lift_phi_phi: np.ndarray
    lift_phi_slope: np.ndarray


def section_integrals(section: Section, modes: SectionModes) -> SectionIntegrals:
    """Inertia, stiffness and aerodynamic integrals of one section by quadrature."""
    x, w = quadrature_grid(section)
    dm = section.mass_at(x) * w
    dl = section.lift_slope.evaluate(x) * w
    phi, dphi, ddphi = modes.shape(x), modes.slope(x), modes.curvature(x)
    ei = section.stiffness_at(x) * w
    return SectionIntegrals(
        **mass_integrals(x, dm, phi)._asdict(),
        modal_stiff=(ddphi * ei) @ ddphi.T,
        lift=float(dl.sum()),
        lift_moment=float(x @ dl),
        lift_inertia=float(x**2 @ dl),
        lift_phi=phi @ dl,
        lift_x_phi=phi @ (x * dl),
        lift_slope=dphi @ dl,
        lift_x_slope=dphi @ (x * dl),
        lift_phi_phi=(phi * dl) @ phi.T,
        lift_phi_slope=(phi * dl) @ dphi.T,
    )


class PropellantIntegrals(NamedTuple):
    """The mass integrals of one mass distribution in a section's modes (module docstring's
    definitions): a section's own (part of :class:`SectionIntegrals`) or its grain's."""

    mass: float
    first_moment: float
    second_moment: float
    modal_inertia: np.ndarray
    modal_moment: np.ndarray
    modal_mass: np.ndarray


def propellant_integrals(
    section: Section, modes: SectionModes, propellant: Propellant | None
) -> PropellantIntegrals:
    """The grain's integrals: ``mass`` spread evenly over ``x_start ... x_end``; zeros
    without a propellant."""
    n = modes.n_modes
    if propellant is None:
        return PropellantIntegrals(0.0, 0.0, 0.0, np.zeros(n), np.zeros(n), np.zeros((n, n)))
    x, w = quadrature_grid(section, (propellant.x_start, propellant.x_end))
    dm = propellant.mass / (propellant.x_end - propellant.x_start) * w
    phi = modes.shape(x)
    return mass_integrals(x, dm, phi)


def mass_integrals(x: np.ndarray, dm: np.ndarray, phi: np.ndarray) -> PropellantIntegrals:
    """The mass integrals (module docstring) of the mass elements ``dm`` at stations ``x``
    with the mode shapes ``phi`` there: a section's, or its grain's."""
    return PropellantIntegrals(
        mass=float(dm.sum()),
        first_moment=float(x @ dm),
        second_moment=float(x**2 @ dm),
        modal_inertia=phi @ dm,
        modal_moment=phi @ (x * dm),
        modal_mass=(phi * dm) @ phi.T,
    )


#: Rows of :attr:`ModelArrays.gusts`.
GUST_START, GUST_LENGTH, GUST_AMPLITUDE, GUST_DIRECTION, GUST_ACROSS_ALTITUDE = range(5)

#: Equal subdivisions of a section for the gust loads' quadrature (besides its lift table's
#: stations), each with 8 Gauss points.
GUST_SUBDIVISIONS = 16


def gust_strips(
    section: Section, modes: SectionModes, n_max: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stations, weights x lift slope and mode shapes for the integrals of a gust's load
    along the section (composite 8-point Gauss, broken at the lift table's stations and at
    :data:`GUST_SUBDIVISIONS` equal parts; the gust varies along the body, so these integrals
    are taken in flight)."""
    breaks = [np.linspace(0.0, section.length, GUST_SUBDIVISIONS + 1), section.lift_slope.x]
    x, w = composite_gauss(breaks, 0.0, section.length, section.length)
    phi = np.zeros((n_max, x.size))
    if modes.n_modes:
        phi[: modes.n_modes] = modes.shape(x)
    return x, w * section.lift_slope.evaluate(x), phi


def gas_flow_integrals(
    section: Section, modes: SectionModes, propellant: Propellant | None, n_max: int
) -> tuple[np.ndarray, np.ndarray]:
    """The integrals of the burnt gas's flow from the grain to the nozzle at the tail, for
    its momentum relative to the vehicle (docs/model.md, section 6.1): with ``w(x)`` the
    share of the mass flow that passes station ``x`` (0 before the grain, rising linearly
    over it, 1 from its end to the tail), rows ``[A_i, B_i, C_i]`` =
    ``int w phi_i, int w phi_i', int w x phi_i'`` and ``[3, 0]`` = ``W0 = int w dx``; and
    ``D_ik = int w phi_i' phi_k``. Zeros without a propellant."""
    rows, d = np.zeros((4, n_max)), np.zeros((n_max, n_max))
    if propellant is None:
        return rows, d
    a, b = propellant.x_start, propellant.x_end
    x, wq = quadrature_grid(section, (a, section.length), extra=(b,))
    share = np.clip((x - a) / (b - a), 0.0, 1.0) * wq
    n = modes.n_modes
    rows[3, 0] = share.sum()
    if n:
        phi, dphi = modes.shape(x), modes.slope(x)
        rows[0, :n] = phi @ share
        rows[1, :n] = dphi @ share
        rows[2, :n] = dphi @ (x * share)
        d[:n, :n] = (dphi * share) @ phi.T
    return rows, d


def assemble(case: Case, sections: MutableMapping | None = None) -> Model:
    """Assemble the numeric model of ``case``: modes, integrals, joint, loads, atmosphere.

    ``sections``, a dictionary the caller keeps, caches each section's modes and integrals
    by the section's inputs (its JSON), so that flights that change no section (a study over
    initial conditions, thrust or the joint) solve the modes once."""
    return assemble_chain(case, tuple(case.sections), (case.joint,), sections)


def assemble_chain(
    case: Case,
    chain: tuple[Section, ...],
    joints: tuple,
    sections: MutableMapping | None = None,
) -> Model:
    """:func:`assemble` of the chain of sections ``chain`` (tail to nose, N >= 1) joined by
    ``joints`` (N - 1 validated joints' fields, joint k between sections k and k + 1), with
    everything else from ``case``. The case schema holds two sections and one joint; this
    is the assembly of any chain (docs/design/chains.md), used for two sections by
    :func:`assemble`."""
    n_sec = len(chain)
    if n_sec < 1 or len(joints) != n_sec - 1:
        raise ValueError(f"a chain of {n_sec} sections needs {n_sec - 1} joints")
    modes, ints = [], []
    for j, section in enumerate(chain):
        # a section whose free tip carries the next one (j = 1 .. N - 2, docs/model.md
        # section 11) gets the static tip shapes in its basis
        carries = 1 <= j < n_sec - 1
        key = f"{carries}{section.model_dump_json()}" if sections is not None else None
        if key is not None and key in sections:
            m, i = sections[key]
            modes.append(m)
            ints.append(i)
            continue
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                modes.append(tip_loaded_modes(section) if carries else section_modes(section))
                ints.append(section_integrals(section, modes[-1]))
        except (np.linalg.LinAlgError, ArithmeticError, ValueError) as err:
            raise CaseError(_non_finite_message(case, [(j, f"its modes fail ({err})")])) from None
        if key is not None:
            sections[key] = (modes[-1], ints[-1])
    modes = tuple(modes)
    layout = StateLayout(tuple(s.n_modes for s in chain))
    n_max = max(1, *layout.n_modes)

    def vec(get) -> np.ndarray:
        out = np.zeros((n_sec, n_max))
        for j, item in enumerate(ints):
            v = np.asarray(get(item, j), float)
            out[j, : v.size] = v
        return out

    def mat(get) -> np.ndarray:
        out = np.zeros((n_sec, n_max, n_max))
        for j, item in enumerate(ints):
            v = np.asarray(get(item, j), float)
            out[j, : v.shape[0], : v.shape[1]] = v
        return out

    def scalars(name: str) -> np.ndarray:
        return np.array([getattr(item, name) for item in ints])

    def tip(j: int, derivative: int) -> np.ndarray:
        m = modes[j]
        if m.n_modes == 0:
            return np.zeros(0)
        evaluate = m.shape if derivative == 0 else m.slope
        return evaluate(np.array([m.length]))[:, 0]

    def damping(item: SectionIntegrals, j: int) -> np.ndarray:
        zeta = chain[j].modal_damping_ratio
        diag = np.diag(item.modal_mass)
        return np.diag(2.0 * zeta * modes[j].frequencies * diag)

    altitude, density, scale_height = density_table(case.aerodynamics)
    aero = case.aerodynamics
    sound_altitude, sound_speed = sound_speed_table(aero)
    if aero.drag_mach is None:
        drag_mach, drag_cd = np.array([0.0]), np.array([[float(aero.drag_coefficient)]])
    else:
        drag_mach = np.array(aero.drag_mach.mach)
        drag_cd = np.array([aero.drag_mach.cd], dtype=float)
    if aero.lift_mach_scale is None:
        lift_mach, lift_scale = np.array([0.0]), np.ones((n_sec, 1))
    elif n_sec != 2:
        raise CaseError("aerodynamics.lift_mach_scale: its factors are of two sections")
    else:
        scale = aero.lift_mach_scale
        lift_mach = np.array(scale.mach)
        lift_scale = np.array([scale.aft, scale.forward], dtype=float)
    thrust = case.thrust
    thrust_time, thrust_curve = thrust.table()
    grain = [propellant_integrals(chain[0], modes[0], case.propellant)]
    grain += [propellant_integrals(chain[j], modes[j], None) for j in range(1, n_sec)]

    def grain_vec(name: str) -> np.ndarray:
        out = np.zeros((n_sec, n_max))
        for j, item in enumerate(grain):
            v = getattr(item, name)
            out[j, : v.size] = v
        return out

    flow_rows, flow_d = gas_flow_integrals(chain[0], modes[0], case.propellant, n_max)
    grain_mass = np.zeros((n_sec, n_max, n_max))
    for j, item in enumerate(grain):
        grain_mass[j, : item.modal_mass.shape[0], : item.modal_mass.shape[1]] = item.modal_mass
    gusts = case.gusts or []
    strips = [gust_strips(sec, m, n_max) for sec, m in zip(chain, modes, strict=True)]
    n_strip = max(len(x) for x, _, _ in strips)

    def strip_array(k: int) -> np.ndarray:
        out = np.zeros((n_sec, n_max, n_strip) if k == 2 else (n_sec, n_strip))
        for j, item in enumerate(strips):
            out[j, ..., : item[k].shape[-1]] = item[k]
        return out

    arrays = ModelArrays(
        n_modes=np.array(layout.n_modes, dtype=np.int64),
        side=np.array([SECTION_SIDE[0]] + [SECTION_SIDE[1]] * (n_sec - 1)),
        length=np.array([s.length for s in chain]),
        mass=scalars("mass"),
        first_moment=scalars("first_moment"),
        second_moment=scalars("second_moment"),
        modal_inertia=vec(lambda i, j: i.modal_inertia),
        modal_moment=vec(lambda i, j: i.modal_moment),
        modal_mass=mat(lambda i, j: i.modal_mass),
        modal_stiff=mat(lambda i, j: i.modal_stiff),
        modal_damp=mat(damping),
        tip_phi=vec(lambda i, j: tip(j, 0)),
        tip_slope=vec(lambda i, j: tip(j, 1)),
        lift=scalars("lift"),
        lift_moment=scalars("lift_moment"),
        lift_inertia=scalars("lift_inertia"),
        lift_phi=vec(lambda i, j: i.lift_phi),
        lift_x_phi=vec(lambda i, j: i.lift_x_phi),
        lift_slope=vec(lambda i, j: i.lift_slope),
        lift_x_slope=vec(lambda i, j: i.lift_x_slope),
        lift_phi_phi=mat(lambda i, j: i.lift_phi_phi),
        lift_phi_slope=mat(lambda i, j: i.lift_phi_slope),
        gravity=float(case.gravity),
        reference_area=float(aero.reference_area),
        drag_mach=drag_mach,
        drag_cd=drag_cd,
        drag_on=1.0 if (drag_cd > 0.0).any() else 0.0,
        lift_mach=lift_mach,
        lift_scale=lift_scale,
        mach_on=1.0 if aero.uses_mach else 0.0,
        sound_altitude=sound_altitude,
        sound_speed=sound_speed,
        wind_altitude=np.array(case.wind.altitude if case.wind else [0.0], dtype=float),
        wind_speed=np.array(case.wind.speed if case.wind else [0.0], dtype=float),
        wind_on=1.0 if case.wind is not None else 0.0,
        gusts=np.array(
            [
                [
                    g.start,
                    g.length,
                    g.amplitude,
                    np.radians(g.direction_deg),
                    g.across == "altitude",
                ]
                for g in gusts
            ]
            or [[0.0, 1.0, 0.0, 0.0, 1.0]],
            dtype=float,
        ).T.copy(),
        gust_on=1.0 if gusts else 0.0,
        strips=np.stack([strip_array(0), strip_array(1)]),
        strip_phi=strip_array(2),
        aero_on=1.0 if aero.enabled else 0.0,
        # the joints' laws are packed below: a restitution needs the vehicle's inertia,
        # from a mass matrix evaluated with these
        **slack_joints(n_sec - 1),
        joint_offsets=np.array([j.offset_rad for j in joints], dtype=float),
        joint_dampings=np.array([j.viscous_damping for j in joints], dtype=float),
        thrust_table=np.stack(
            [thrust_time, thrust_curve, running_impulse(thrust_time, thrust_curve)]
        ),
        total_impulse=thrust.total_impulse,
        prop_on=1.0 if case.propellant is not None else 0.0,
        prop_scalars=np.array(
            [
                [getattr(g, name) for g in grain]
                for name in ("mass", "first_moment", "second_moment")
            ]
        ),
        prop_modal=np.stack([grain_vec("modal_inertia"), grain_vec("modal_moment")]),
        prop_modal_mass=grain_mass,
        gas_flow=flow_rows,
        gas_flow_d=flow_d,
        misalignment_amplitude=float(np.radians(thrust.misalignment_amplitude_deg)),
        misalignment_frequency=float(thrust.misalignment_frequency),
        atmosphere_altitude=altitude,
        atmosphere_density=density,
        atmosphere_scale_height=scale_height,
        law_token=registry.law_token(),
    )
    packed = [
        registry.pack(joint, lambda k=k: joint_inertia(arrays, k)) for k, joint in enumerate(joints)
    ]
    arrays = arrays._replace(**pack_joints(packed))
    check_finite(case, arrays)
    return Model(case=case, modes=modes, layout=layout, arrays=arrays, joints=tuple(joints))


def pack_joints(packed: list[tuple[int, np.ndarray, np.ndarray]]) -> dict[str, np.ndarray]:
    """``joint_kinds``, ``joint_tables`` and ``joint_parameters`` of the joints' packed laws
    (``(kind, table, parameters)`` each), the tables and parameters zero-padded to the
    largest (a law reads its sizes from its table, not from its shape)."""
    rows = max((t.shape[0] for _, t, _ in packed), default=1)
    cols = max((t.shape[1] for _, t, _ in packed), default=1)
    width = max((v.size for _, _, v in packed), default=1)
    tables = np.zeros((len(packed), rows, cols))
    params = np.zeros((len(packed), width))
    for k, (_, table, values) in enumerate(packed):
        tables[k, : table.shape[0], : table.shape[1]] = table
        params[k, : values.size] = values
    kinds = np.array([kind for kind, _, _ in packed], dtype=np.int64)
    return {"joint_kinds": kinds, "joint_tables": tables, "joint_parameters": params}


def slack_joints(n_joints: int) -> dict[str, np.ndarray]:
    """The joint arrays of ``n_joints`` slack linear springs (no moment): whole law tables
    and slider arrays, as a compiled law reads its rows without checking the shape."""
    return pack_joints([(registry.LINEAR, linear_table(0.0), np.zeros(N_SLIDER))] * n_joints)


def joint_direction(arrays: ModelArrays, k: int) -> np.ndarray:
    """``c_k``: joint ``k``'s deflection is ``c_k . q - offset_k`` (its forward pitch less its
    aft side's tangent; beyond the first joint the aft section's tip slope turns it)."""
    n_sec = arrays.n_sections
    nd = 2 + n_sec + int(arrays.n_modes.sum())
    u = np.zeros(nd)
    u[2 + k], u[3 + k] = -1.0, 1.0
    if k >= 1:
        start = 2 + n_sec + int(arrays.n_modes[:k].sum())
        n = int(arrays.n_modes[k])
        u[start : start + n] = -arrays.side[k] * arrays.tip_slope[k, :n]
    return u


def joint_inertia(arrays: ModelArrays, k: int = 0) -> float:
    """The vehicle's inertia about joint ``k``'s deflection at rest, ``1 / (u' M^-1 u)`` with
    ``u`` the deflection's direction (:func:`joint_direction`) and ``M`` the mass matrix at
    ``q = 0`` of the dry vehicle, its propellant burnt (every other coordinate free: the
    effective inertia of an impact of the sections on either side) [kg m^2]."""
    from slenderflight.dynamics import mass_matrix_and_forces

    u = joint_direction(arrays, k)
    nd = u.size
    # the dry vehicle (no propellant left): its contacts are mostly in the coast
    mass, _ = mass_matrix_and_forces(0.0, np.zeros(2 * nd), 0.0, arrays._replace(prop_on=0.0))
    mass = np.tril(mass) + np.tril(mass, -1).T
    return float(1.0 / (u @ np.linalg.solve(mass, u)))


#: The case fields that feed each array of :class:`ModelArrays` (per section: under
#: ``sections.j``), for the message of a non-finite model.
_SOURCES = {
    "length": ("length",),
    "mass": ("mass_per_length", "length"),
    "first_moment": ("mass_per_length", "length"),
    "second_moment": ("mass_per_length", "length"),
    "modal_inertia": ("mass_per_length", "length", "n_modes"),
    "modal_moment": ("mass_per_length", "length", "n_modes"),
    "modal_mass": ("mass_per_length", "length", "n_modes"),
    "modal_stiff": ("bending_stiffness", "mass_per_length", "length", "n_modes"),
    "modal_damp": ("modal_damping_ratio", "bending_stiffness", "mass_per_length"),
    "tip_phi": ("n_modes", "n_elements", "length"),
    "tip_slope": ("n_modes", "n_elements", "length"),
}
_SCALAR_SOURCES = {
    "gravity": "gravity",
    "reference_area": "aerodynamics.reference_area",
    "drag_cd": "aerodynamics.drag_coefficient",
    "lift_scale": "aerodynamics.lift_mach_scale",
    "sound_speed": "aerodynamics.speed_of_sound",
    "wind_speed": "wind.speed",
    "gusts": "gusts",
    "joint_tables": "joint",
    "joint_parameters": "joint",
    "joint_offsets": "joint.offset_deg",
    "joint_dampings": "joint.damping",
    "thrust_table": "thrust.curve",
    "total_impulse": "thrust.curve",
    "prop_scalars": "propellant",
    "prop_modal": "propellant",
    "prop_modal_mass": "propellant",
    "gas_flow": "propellant",
    "gas_flow_d": "propellant",
    "misalignment_amplitude": "thrust.misalignment_amplitude_deg",
    "misalignment_frequency": "thrust.misalignment_frequency",
    "atmosphere_altitude": "aerodynamics.atmosphere",
    "atmosphere_density": "aerodynamics.density",
}


def check_finite(case: Case, arrays: ModelArrays) -> None:
    """Raise :class:`CaseError` naming the likely case fields if any array of the model is
    not finite (the schema's bounds are meant to make this impossible)."""
    problems: list[str] = []
    sections: list[tuple[int, str]] = []
    for name, value in arrays._asdict().items():
        value = np.asarray(value, dtype=float)
        if name == "atmosphere_scale_height":  # +inf: no exponential continuation
            if np.isnan(value) or value <= 0.0:
                problems.append(f"  aerodynamics.atmosphere: {name} is {float(value)!r}")
            continue
        if np.all(np.isfinite(value)):
            continue
        if name in _SCALAR_SOURCES:
            problems.append(f"  {_SCALAR_SOURCES[name]}: {name} is not finite")
            continue
        for j in range(arrays.n_sections):
            if not np.all(np.isfinite(value[j])):
                sections.append((j, f"{name} is not finite"))
    if problems or sections:
        raise CaseError(_non_finite_message(case, sections, problems))


def _non_finite_message(
    case: Case, sections: list[tuple[int, str]], problems: list[str] | None = None
) -> str:
    lines = list(problems or [])
    for j, what in sections:
        name = what.split(" ", 1)[0]
        fields = _SOURCES.get(name, ("mass_per_length", "bending_stiffness", "lift_slope"))
        if name.startswith("lift"):
            fields = ("lift_slope", "length")
        if what.startswith("its modes"):
            fields = ("bending_stiffness", "mass_per_length", "n_elements")
        first, *others = (f"sections.{j}.{f}" for f in fields)
        also = f" (check also {', '.join(others)})" if others else ""
        lines.append(f"  {first}: section {j + 1}: {what}{also}")
    n = len(lines)
    header = f"case {case.name!r} does not assemble to a finite model ({n} problem"
    return header + ("s" if n != 1 else "") + "):\n" + "\n".join(lines)
