"""Before a flight: a lower bound of its cost, and a warning when it is large.

:func:`estimated_cost` bounds the work from what the integrator must resolve over the span
the flight can last: the stiffest eigenvalues of the assembled model's Jacobian at the
initial state (its structure, its joint in the region of its law the flight starts in, and
the loads on its inertia) against DOP853's stability region, and the thrust misalignment's
period. :func:`warn_if_slow` turns a large bound into a :class:`SlowFlightWarning` that
names the cause (the frequency, and the stiffness or mass it comes from) and what to
change. :func:`slenderflight.simulation.simulate` calls it before every flight. The
estimate is deterministic: it reads the model and the initial state, never a clock.
"""

from __future__ import annotations

import math
import warnings
from functools import lru_cache

import numpy as np

from slenderflight.assembly import Model, joint_direction
from slenderflight.dynamics import at


class SlowFlightWarning(UserWarning):
    """A flight whose estimated cost is large for the chosen method (see :func:`warn_if_slow`)."""


#: DOP853's stability limit along the imaginary axis, |h lambda| <= 5.96 (from its
#: stability function R(z) = 1 + z b^T (I - z A)^-1 1; 6.39 on the negative real axis;
#: :func:`stability_radius` along any other direction).
DOP853_IMAGINARY_LIMIT = 5.96
#: Right-hand-side evaluations per second assumed for the estimate, per state component
#: (1.3-1.5 us per evaluation at 12 states on this project's 2-core machine).
_EVALUATIONS_PER_SECOND_12 = 7e5
#: Estimated wall time above which simulate warns [s].
SLOW_FLIGHT_SECONDS = 300.0
#: The initial excitation (in units of the error tolerance, see :func:`stiff_spectrum`)
#: above which method "auto" is taken to resolve a mode with DOP853 rather than hand it
#: to Radau. Measured at rtol 1e-7 (the default): a 1e12 N m/rad joint spring excited at
#: 4.6e-4 held auto's DOP853 at h omega = 1.5 (1.02 M evaluations in 0.02 s, no Radau
#: segment), and so did it at 4.6e-5 (rtol 1e-6); at 4.6e-6 (rtol 1e-5) auto went over to
#: Radau, as it did for 1e12 N m^2 sections at 8 modes, excited at 5.5e-7.
AUTO_EXCITED = 1e-5
#: The complex step of the Jacobian (as in :mod:`slenderflight.linearize`).
COMPLEX_STEP = 1e-30
#: Explicit methods, whose step is held by the stability region on every mode.
_EXPLICIT = ("DOP853", "RK45")


@lru_cache(maxsize=1)
def _stability_polynomial() -> np.ndarray:
    """The coefficients of DOP853's stability polynomial ``R(z) = sum_k c_k z^k`` (explicit:
    ``c_k = b^T A^(k-1) 1``, degree 12), highest power first (for :func:`numpy.polyval`)."""
    from slenderflight.integrate.dop853_tables import N_STAGES, A, B

    a, b = np.asarray(A)[:N_STAGES, :N_STAGES], np.asarray(B)[:N_STAGES]
    coefficients = [1.0]
    power = np.ones(N_STAGES)
    for _ in range(N_STAGES):
        coefficients.append(float(b @ power))
        power = a @ power
    return np.array(coefficients[::-1])


@lru_cache(maxsize=1)
def _radius_table() -> tuple[np.ndarray, np.ndarray]:
    """DOP853's stability radius along rays from 90 deg (the imaginary axis) to 180 deg
    (the negative real axis), every 0.5 deg: the first ``r`` where ``|R(r e^(i angle))|``
    exceeds 1 (to 1e-3)."""
    poly = _stability_polynomial()
    angles = np.radians(np.arange(90.0, 180.01, 0.5))
    r = np.arange(1e-3, 10.0, 1e-3)
    values = np.abs(np.polyval(poly, r[None, :] * np.exp(1j * angles)[:, None]))
    outside = values > 1.0 + 1e-12
    first = np.where(outside.any(axis=1), outside.argmax(axis=1), r.size)
    return angles, r[np.maximum(first - 1, 0)]


def stability_radius(lam: np.ndarray) -> np.ndarray:
    """DOP853's stability radius along the direction of each eigenvalue ``lam``: the
    largest ``|h lambda|`` with ``h lambda`` in the method's stability region (5.96 on the
    imaginary axis, 6.39 on the negative real axis, up to 6.77 between). A growing mode
    (``Re lambda > 0``) is given the imaginary axis's: its oscillation must be resolved."""
    lam = np.asarray(lam, dtype=complex)
    angles, radii = _radius_table()
    angle = np.clip(np.abs(np.angle(lam)), angles[0], angles[-1])
    return np.interp(angle, angles, radii)


def stiff_spectrum(
    model: Model,
    opts,
    y0=None,
    region: int | np.ndarray | None = None,
    memory: float | np.ndarray | None = None,
) -> dict:
    """The eigenvalues of the flight's Jacobian at its initial state, and how much the
    initial state excites each.

    The Jacobian is the complex-step derivative of the right-hand side the flight
    integrates (as Radau's, :func:`slenderflight.integrate.radau.jacobian`), at ``y0``
    (default: the case's initial state), with the joint law's region and memory the flight
    starts in and the thrust on if there is a burn. Its eigenvalues hold the structure's modes, the
    joint's mode on the stiffness of that region (a bilinear spring's inner_stiffness, a
    piecewise-linear law's slope there, a hysteretic element's stiffness while it is
    elastic) and the aerodynamic loads on the vehicle's inertia: tiny masses or inertias
    show as large eigenvalues.

    The excitation of mode ``i`` is the size of its transient in the linearised flight
    ``y' = f0 + J (y - y0)``, ``v_i (w_i^H f0) / (lambda_i w_i^H v_i)``, in units of the
    error tolerance ``atol + rtol |y0|`` (largest component).

    Returns ``lam`` (the eigenvalues), ``vectors`` (right eigenvectors, columns),
    ``excitation``, and the state ``y0``, ``region``, ``memory`` and ``thrust_on`` used;
    ``lam`` is empty where the Jacobian is not finite.
    """
    import scipy.linalg as sla

    from slenderflight.simulation import _initial_joints, initial_state

    y0 = initial_state(model) if y0 is None else np.array(y0, dtype=float)
    if region is None or memory is None:
        region, memory = _initial_joints(y0, model)
    region, memory = _joint_state(region, memory)
    thrust_on = 1.0 if model.burn_time > 0.0 else 0.0
    out = {
        "lam": np.zeros(0, complex),
        "vectors": np.zeros((y0.size, 0), complex),
        "excitation": np.zeros(0),
        "y0": y0,
        "region": region,
        "memory": memory,
        "thrust_on": thrust_on,
    }
    if not np.all(np.isfinite(y0)):
        return out
    p = model.arrays
    with np.errstate(all="ignore"):
        jac, f0 = _jacobian(y0, thrust_on, p, region, memory)
    if not (np.all(np.isfinite(jac)) and np.all(np.isfinite(f0))):
        return out
    try:
        lam, left, right = sla.eig(jac, left=True, right=True)
    except (np.linalg.LinAlgError, ValueError):  # no convergence: no estimate from it
        return out
    with np.errstate(all="ignore"):
        projection = (left.conj().T @ f0) / np.einsum("ij,ij->j", left.conj(), right)
        scale = opts.atol + opts.rtol * np.abs(y0)
        size = np.max(np.abs(right) / scale[:, None], axis=0)
        excitation = np.abs(projection / lam) * size
    excitation = np.where(np.isfinite(excitation), excitation, np.inf)
    out.update(lam=lam, vectors=right, excitation=excitation)
    return out


def _joint_state(regions, memories):
    """The joints' regions and memories as the kernels take them: one value for one joint
    (the two-section vehicle's), arrays for a chain."""
    regions, memories = np.asarray(regions, np.int64), np.asarray(memories, float)
    if regions.size == 1:
        return int(regions[0]), float(memories[0])
    return regions, memories


def _jacobian(y0, thrust_on, p, region, memory) -> tuple[np.ndarray, np.ndarray]:
    """``d rhs / d y`` by the complex step (Radau's own, exact to round-off), and ``rhs``
    itself (through the same complex entry of the right-hand side)."""
    from slenderflight.dynamics import rhs
    from slenderflight.integrate.radau import jacobian

    jac = jacobian(0.0, y0, thrust_on, p, region, memory)
    f0 = rhs(0.0, y0.astype(complex), thrust_on, p, region, memory).real
    return jac, f0


def estimated_cost(
    model: Model,
    opts,
    y0=None,
    region: int | np.ndarray | None = None,
    memory: float | np.ndarray | None = None,
) -> dict:
    """A lower bound of a flight's cost from what must be resolved, before flying it.

    * the span: ``max_time``, or less where gravity brings the vehicle down sooner (a
      vertical shot with the whole thrust impulse: ``burn + v_max / g`` plus the fall from
      the apex and the initial altitude);
    * an explicit method needs ``h lambda`` within its stability region for every
      eigenvalue ``lambda`` of the flight's Jacobian (:func:`stiff_spectrum`): ``h <=
      r(arg lambda) / |lambda|``, ``r`` DOP853's stability radius along that direction
      (:func:`stability_radius`; 5.96 on the imaginary axis), over the whole span.
      ``method = "auto"`` counts it where the eigenvalue that sets the floor is excited by
      the initial state above :data:`AUTO_EXCITED` of the tolerance (DOP853 resolves it;
      an unexcited one lets DOP853 reach its stability limit, where auto's stiffness test
      hands the segment to Radau); Radau, BDF and LSODA none. The spectrum is the
      initial state's, with the joint in the region of its law it starts in: a stiffer
      stop it only touches in contacts is not counted;
    * any method needs at least two steps per period of the thrust misalignment during the
      burn (DOP853 takes 3-8 at rtol 1e-7).

    Returns the span, the step floor of the piece that costs most and what sets it
    (``cause``: "structure" for the Jacobian's spectrum, "thrust", or "" when nothing
    does), the evaluations (12 per step) and the wall time they imply, ``omega_top`` (the
    limiting eigenvalue's modulus [rad/s]), ``source``, a sentence naming what that
    eigenvalue comes from and what to change, and ``source_kind`` ("joint", "section" or
    "loads": a joint stiffness, a section's modes, the loads on the vehicle's inertia).
    """
    case = model.case
    span = opts.max_time
    g = case.gravity
    if g > 0.0:
        mass = float(np.sum(model.arrays.mass))
        impulse_speed = case.thrust.force * min(case.thrust.burn_time, span) / mass
        v_up = max(case.initial.speed * math.sin(math.radians(case.initial.launch_angle_deg)), 0)
        v_max = v_up + impulse_speed
        fall = math.sqrt(2.0 * (case.initial.altitude + v_max**2 / (2.0 * g)) / g)
        span = min(span, case.thrust.burn_time + v_max / g + fall)
    pieces = {}  # what sets a step floor: (duration, floor)
    explicit = opts.method in _EXPLICIT or (opts.method == "auto" and opts.backend == "scipy")
    omega_top, source, kind = 0.0, "", ""
    if explicit or opts.method == "auto":
        spectrum = stiff_spectrum(model, opts, y0, region, memory)
        lam = spectrum["lam"]
        moving = np.abs(lam) > 0.0
        if moving.any():
            floors = np.full(lam.size, np.inf)
            floors[moving] = stability_radius(lam[moving]) / np.abs(lam[moving])
            top = int(np.argmin(floors))
            # compiled auto: DOP853 reaching its stability limit on a mode the flight does
            # not excite fires the stiffness test (Radau takes over); one it excites holds
            # the step by accuracy first, and auto stays explicit
            if explicit or spectrum["excitation"][top] >= AUTO_EXCITED:
                omega_top = float(abs(lam[top]))
                pieces["structure"] = (span, float(floors[top]))
                with np.errstate(all="ignore"):
                    kind, source = _source(model, spectrum, top)
    omega = case.thrust.misalignment_frequency
    if case.thrust.force > 0.0 and case.thrust.misalignment_amplitude_deg != 0.0 and omega > 0:
        pieces["thrust"] = (min(case.thrust.burn_time, span), math.pi / omega)
    steps = {name: duration / floor for name, (duration, floor) in pieces.items()}
    cause = max(steps, key=steps.get) if steps else ""
    evaluations = 12.0 * sum(steps.values())
    per_second = _EVALUATIONS_PER_SECOND_12 * 12.0 / model.layout.n_state
    return {
        "span_s": span,
        "step_floor_s": pieces[cause][1] if cause else math.inf,
        "evaluations": evaluations,
        "wall_time_s": evaluations / per_second,
        "omega_top": omega_top,
        "cause": cause,
        "source": source,
        "source_kind": kind,
    }


def _source(model: Model, spectrum: dict, i: int) -> tuple[str, str]:
    """What eigenvalue ``i`` of the spectrum comes from, and what to change, as ``(kind,
    sentence)``: by the share of its mode's kinetic energy ``|lambda|^2 q^H M q`` that the
    joint's spring and each section's bending store: the largest of them, when together
    they hold at least half (a coupled mode is named by its largest share); otherwise the
    loads on the inertia, aerodynamic mostly."""
    from slenderflight.dynamics import mass_matrix_and_forces

    p, lay = model.arrays, model.layout
    nd = lay.n_dof
    lam, q = complex(spectrum["lam"][i]), spectrum["vectors"][:nd, i]
    region, y0 = spectrum["region"], spectrum["y0"]
    mass, _ = mass_matrix_and_forces(0.0, y0, spectrum["thrust_on"], p, region, spectrum["memory"])
    mass = np.tril(mass) + np.tril(mass, -1).T
    kinetic = np.abs(lam) ** 2 * float(np.real(q.conj() @ mass @ q))
    if not (np.isfinite(kinetic) and kinetic > 0.0):
        return "loads", "the model's dynamics; method = 'Radau' (implicit)"
    shares, k_joints = {}, []
    for k in range(p.n_joints):
        law = model.law(k)
        k_joints.append(
            law.tangent(p.joint_tables[k], p.joint_parameters[k], int(at(spectrum["region"], k)))[0]
        )
        shares[("joint", k)] = k_joints[k] * np.abs(joint_direction(p, k) @ q) ** 2 / kinetic
    for j in range(p.n_sections):
        n = int(p.n_modes[j])
        qj = q[lay.eta(j)]
        stiff = p.modal_stiff[j, :n, :n]
        shares[j] = float(np.real(qj.conj() @ stiff @ qj)) / kinetic
    what = max(shares, key=shares.get)
    total = float(np.sum(p.mass))
    if sum(shares.values()) < 0.5:  # neither the joint nor the bending: the loads
        return "loads", (
            f"the loads on the vehicle's inertia (mostly aerodynamic; its mass is "
            f"{total:.3g} kg: check sections.*.mass_per_length); a heavier vehicle, or "
            "method = 'Radau' (implicit)"
        )
    if isinstance(what, tuple):
        k = what[1]
        u = joint_direction(p, k)
        k_joint, law = k_joints[k], model.law(k)
        try:
            inertia = float(1.0 / (u @ np.linalg.solve(mass, u)))
        except np.linalg.LinAlgError:
            inertia = math.nan
        source = law.stiffness_source(model.joints[k], int(at(spectrum["region"], k)))
        if p.n_joints > 1:
            source = f"joint {k + 1}'s {source}"
        return "joint", (
            f"the joint's spring: {source} = "
            f"{k_joint:.3g} N m/rad "
            f"in the region of its law the flight starts in, on the vehicle's inertia about "
            f"the joint, {inertia:.3g} kg m^2: sqrt(K/I) = {np.sqrt(k_joint / inertia):.3g} "
            "rad/s; a softer law there, joint.rigid = true for a joint that does not "
            "deflect, or method = 'Radau' (implicit)"
        )
    n_modes = int(p.n_modes[what])
    cantilever = float(np.max(model.modes[what].frequencies))
    modes = f"{n_modes} mode" + ("s" if n_modes != 1 else "")
    return "section", (
        f"section {what + 1}'s bending ({modes}, up to {cantilever:.3g} rad/s "
        f"cantilevered; sections.{what}.bending_stiffness over sections.{what}.mass_per_length,"
        f" a section of {float(p.mass[what]):.3g} kg); fewer modes (sections.{what}.n_modes),"
        " or method = 'Radau' (implicit)"
    )


def warn_if_slow(
    model: Model,
    opts,
    y0=None,
    region: int | np.ndarray | None = None,
    memory: float | np.ndarray | None = None,
) -> str:
    """Warn (:class:`SlowFlightWarning`) before a flight estimated to take more than
    :data:`SLOW_FLIGHT_SECONDS`, naming what makes it slow and what to change (the state,
    region and memory the flight starts from as for :func:`estimated_cost`). Returns the
    reason given ("" when the flight is not estimated slow)."""
    cost = estimated_cost(model, opts, y0, region, memory)
    if cost["wall_time_s"] <= SLOW_FLIGHT_SECONDS:
        return ""
    if cost["cause"] == "structure":
        held = f"the explicit {opts.method}"
        if opts.method == "auto" and opts.backend == "scipy":
            held = "the explicit DOP853 (method 'auto' on the SciPy back-end)"
        elif opts.method == "auto":
            held = "method 'auto' (DOP853 over a mode the flight excites)"
        mode = "the top structural mode"
        if cost["source_kind"] == "loads":
            mode = "the model's fastest mode"
        why = (
            f"{mode} ({cost['omega_top']:.3g} rad/s) holds {held} to steps below "
            f"{cost['step_floor_s']:.2g} s; it comes from {cost['source']}"
        )
    else:
        why = (
            f"the thrust misalignment ({model.case.thrust.misalignment_frequency:.3g} rad/s) "
            f"needs steps below {cost['step_floor_s']:.2g} s during the burn"
        )
    warnings.warn(
        f"this flight is estimated to take more than {cost['wall_time_s']:.3g} s "
        f"({cost['evaluations']:.3g} right-hand-side evaluations over up to "
        f"{cost['span_s']:.3g} s of flight): {why}; solver.max_wall_time bounds it",
        SlowFlightWarning,
        stacklevel=3,
    )
    return why
