"""Linearisation of the simulator's own equations about straight flight at speed U.

The Jacobian is the complex-step derivative of :func:`slenderflight.dynamics.rhs` (exact to
round-off, Squire & Trapp 1998), taken at the reference state ``theta1 = theta2 = 0``,
``eta = 0``, joint velocity ``(U, 0)``. From the full first-order system the axial
coordinate and velocity (``X``, ``X_dot``) and the lateral position ``Y`` are dropped: at the
reference none of the other equations depends on them.

Flight-path invariance. Without gravity a straight flight rotated by a small angle gamma is
again a straight flight: the direction ``theta1 = theta2 = gamma``, ``Y_dot = U gamma`` is an
exact zero root. For ``U > 0`` the coordinates are changed to
``a_j = theta_j - gamma`` and ``gamma = Y_dot / U``; gamma's column is then zero and it is
removed, which leaves the system of the angles of attack ``a_j``, the modal coordinates and
the rates, whose eigenvalues are those of the vehicle less that trivial root. With gravity or
thrust on (or at ``U = 0``) the lateral velocity ``Y_dot`` is kept as a state instead.

The linearisation is about straight flight through still air (a case's wind is left out).
Zero-lift drag is left out: with it a straight flight at constant speed is not a solution
(it decelerates), and the paper's stability analysis has none. Mach-dependent lift slopes
(``aerodynamics.lift_mach_scale``) enter at the reference's Mach number, U over the speed
of sound at the reference altitude (0 m), and their derivative with speed (zero at the
reference, where the angles of attack are zero) through the complex step.

A non-smooth joint law has no single linearisation: :func:`linearize` takes one region of
the law (``joint_region``: its slope and its contact dashpot, the law's bounds listed by
:meth:`slenderflight.joints.piecewise.PiecewiseLinear.tangent_states`), or a joint
stiffness to use (0 for the slack joint, K for the joint in contact), and always a linear
law.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slenderflight.assembly import Model, ModelArrays, pack_joints
from slenderflight.case import CaseError
from slenderflight.dynamics import mass_matrix_and_forces, rhs
from slenderflight.joints import registry
from slenderflight.joints.piecewise import linear_table

COMPLEX_STEP = 1e-30


@dataclass(frozen=True)
class LinearSystem:
    """``x_dot = A x`` about straight flight at ``speed``, with named states."""

    speed: float
    matrix: np.ndarray
    state_names: tuple[str, ...]
    joint_stiffness: float
    flight_path_removed: bool


def linear_joints(arrays, kind: int, table: np.ndarray) -> dict[str, np.ndarray]:
    """The joint arrays of the model ``arrays`` with its joint's law replaced by ``kind``
    with ``table`` (a linearised or a held joint) and its neutral angle by 0."""
    packed = [(kind, table, np.zeros(arrays.joint_parameters.shape[1]))]
    return {**pack_joints(packed), "joint_offsets": np.zeros(1)}


def structural_modes(model: Model, joint_stiffness: float | None = None):
    """Free-free natural frequencies [rad/s] and mode shapes of the structure at rest.

    Generalised eigenproblem ``K v = w^2 M v`` with ``M`` the model's mass matrix at
    ``q = 0`` and ``K`` the complex-step Jacobian of the restoring forces (joint and
    bending), both in ``(Y, theta1, theta2, eta...)``; the rigid-body roots are zero.
    """
    import scipy.linalg as sla

    _refuse_rigid(model)
    k_joint, _ = joint_state(model, joint_stiffness, None)
    arrays = model.arrays._replace(
        **linear_joints(model.arrays, registry.LINEAR, linear_table(k_joint)),
        gravity=0.0,
        aero_on=0.0,
    )
    nd = model.layout.n_dof
    y0 = np.zeros(model.layout.n_state)
    mass, _ = mass_matrix_and_forces(0.0, y0, 0.0, arrays)
    stiff = np.empty((nd, nd))
    for k in range(nd):
        y = y0.astype(complex)
        y[k] += 1j * COMPLEX_STEP
        stiff[:, k] = -mass_matrix_and_forces(0.0, y, 0.0, arrays)[1].imag / COMPLEX_STEP
    keep = slice(1, nd)  # drop the axial coordinate X
    w2, shapes = sla.eigh(0.5 * (stiff + stiff.T)[keep, keep], mass[keep, keep])
    return np.sqrt(np.clip(w2, 0.0, None)), shapes


def at_ignition(arrays: ModelArrays) -> ModelArrays:
    """The vehicle of ``arrays`` frozen at ignition for the linearisation: its propellant
    counted in the dry integrals (no mass flow), and a thrust curve replaced by its mean
    over the burn (``I_total / t_burn``), constant in time (a constant thrust is left as
    it is)."""
    out = arrays
    if arrays.prop_on > 0.0:
        grain = arrays.prop_scalars
        out = out._replace(
            mass=arrays.mass + grain[0],
            first_moment=arrays.first_moment + grain[1],
            second_moment=arrays.second_moment + grain[2],
            modal_inertia=arrays.modal_inertia + arrays.prop_modal[0],
            modal_moment=arrays.modal_moment + arrays.prop_modal[1],
            modal_mass=arrays.modal_mass + arrays.prop_modal_mass,
            prop_on=0.0,
        )
    table = arrays.thrust_table
    if table.shape[1] > 2 or (table.shape[1] == 2 and table[1, 0] != table[1, 1]):
        mean = arrays.total_impulse / table[0, -1]
        end = table[0, -1]
        out = out._replace(
            thrust_table=np.array([[0.0, end], [mean, mean], [0.0, arrays.total_impulse]])
        )
    return out


def joint_state(model: Model, joint_stiffness, joint_region) -> tuple[float, float]:
    """``(stiffness, contact dashpot)`` of the linearised joint (see :func:`linearize`):
    the law's tangent in a region, by default in its default region (for a hysteretic
    element: elastic, the small motions about straight flight)."""
    law = model.law(0)
    table, params = model.arrays.joint_tables[0], model.arrays.joint_parameters[0]
    if joint_region is not None:
        if joint_stiffness is not None:
            raise ValueError("give joint_stiffness or joint_region, not both")
        return law.tangent(table, params, int(joint_region))
    k_default, dashpot = law.tangent(table, params, law.default_region(table, params))
    if joint_stiffness is None:
        return k_default, dashpot
    k_joint = float(joint_stiffness)
    if not k_joint >= 0.0:
        raise ValueError(f"joint_stiffness must be >= 0 N m/rad, got {k_joint}")
    # the contact dashpot acts on a stop only: not on the slack joint
    return k_joint, dashpot if k_joint > 0.0 else 0.0


def _refuse_rigid(model: Model) -> None:
    if len(model.joints) != 1:
        raise CaseError(
            f"joints: the eigen-analysis is of a vehicle with one joint; this one has "
            f"{len(model.joints)} (a chain's linearisation per joint state is not built yet)"
        )
    if model.law(0).name == "rigid":
        raise CaseError(
            "joint.rigid: the eigen-analysis is of the jointed vehicle (its joint spring "
            "slack and in contact); a rigid joint has none. Give joint.stiffness instead"
        )


def reference_state(model: Model, speed: float) -> np.ndarray:
    """The straight-flight state about which the vehicle is linearised."""
    y = np.zeros(model.layout.n_state)
    y[model.layout.rate(model.layout.X)] = speed
    return y


def full_jacobian(arrays, y0: np.ndarray, thrust_on: float = 0.0) -> np.ndarray:
    """Complex-step Jacobian ``d rhs / d y`` of the full first-order system."""
    n = y0.size
    jac = np.empty((n, n))
    for k in range(n):
        y = y0.astype(complex)
        y[k] += 1j * COMPLEX_STEP
        jac[:, k] = rhs(0.0, y, thrust_on, arrays).imag / COMPLEX_STEP
    return jac


def linearize(
    model: Model,
    speed: float,
    *,
    joint_stiffness: float | None = None,
    joint_region: int | None = None,
    gravity: bool = False,
    thrust: bool = False,
) -> LinearSystem:
    """Linear system of the vehicle in straight flight at ``speed`` [m/s].

    The joint takes the linear law of region ``joint_region`` of its law (its slope and its
    contact dashpot), or a spring ``joint_stiffness`` (with the contact dashpot if it is
    above 0; pass 0 for the slack joint); by default the joint in contact (the region above
    the home one). Gravity and thrust are off unless asked for.
    """
    if speed < 0.0:
        raise ValueError(f"speed must be >= 0 m/s, got {speed}")
    lay = model.layout
    _refuse_rigid(model)
    k_joint, dashpot = joint_state(model, joint_stiffness, joint_region)
    # a region the law holds the joint in: the rigid joint's fold, theta2 as theta1
    law = model.law(0)
    locked = joint_region is not None and bool(
        law.held(int(joint_region), model.arrays.joint_parameters[0])
    )
    arrays = at_ignition(model.arrays)._replace(
        **linear_joints(
            model.arrays,
            registry.HELD if locked else registry.LINEAR,
            linear_table(k_joint, dashpot),
        ),
        gravity=model.arrays.gravity if gravity else 0.0,
        drag_on=0.0,  # straight flight at a frozen speed: drag would decelerate it
        wind_on=0.0,  # about straight flight through still air
        gust_on=0.0,  # and without its gusts
    )
    jac = full_jacobian(arrays, reference_state(model, speed), 1.0 if thrust else 0.0)
    nd = lay.n_dof
    names = lay.coordinate_names()
    positions = list(range(2, nd))  # theta1, theta2, eta...
    if locked:  # theta2 = theta1 + const: its columns join theta1's, its rows go
        jac[:, 2] += jac[:, 3]
        jac[:, nd + 2] += jac[:, nd + 3]
        positions.remove(3)
    rates = [nd + 1] + [nd + i for i in positions]  # Y_dot, theta rates, eta rates
    keep = positions + rates
    a_red = jac[np.ix_(keep, keep)]
    state_names = (
        [names[i] for i in positions] + ["Y_rate"] + [f"{names[i]}_rate" for i in positions]
    )
    removed = speed > 0.0 and not gravity and not thrust
    if removed:
        angles = (0,) if locked else (0, 1)
        a_red, state_names = _remove_flight_path(a_red, state_names, speed, len(positions), angles)
    return LinearSystem(
        speed=float(speed),
        matrix=a_red,
        state_names=tuple(state_names),
        joint_stiffness=k_joint,
        flight_path_removed=removed,
    )


def _remove_flight_path(a_red, names, speed, n_pos, angles=(0, 1)):
    """Change (theta_j, Y_dot) to (a_j = theta_j - gamma, gamma = Y_dot / U); drop gamma.
    ``angles`` are the pitch angles' states (one when the joint is held)."""
    n = a_red.shape[0]
    i_ydot = n_pos
    transform = np.eye(n)  # old = T @ new, new = (a1, a2, eta, gamma, rates)
    for i in angles:
        transform[i, i_ydot] = 1.0
    transform[i_ydot, i_ydot] = speed
    a_new = np.linalg.solve(transform, a_red @ transform)
    column = a_new[:, i_ydot]
    scale = np.abs(a_new).max()
    if np.abs(column).max() > 1e-9 * scale:
        raise RuntimeError("flight-path direction is not a zero root; cannot remove it")
    keep = [i for i in range(n) if i != i_ydot]
    new_names = [f"alpha{i + 1}" for i in angles]
    new_names += [*names[len(angles) : n_pos], *names[n_pos + 1 :]]
    return a_new[np.ix_(keep, keep)], new_names
