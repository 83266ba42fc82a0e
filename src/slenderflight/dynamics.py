"""Equations of motion ``M(q) q_ddot = f(t, q, q_dot)`` and derived outputs.

Pure functions of ``(t, y, thrust_on, arrays)``, compiled with Numba. They accept a complex
state as well (branch decisions use the real part), so that the linearisation can take an
exact complex-step derivative of the very function the simulator integrates. The derivation
is in ``docs/model.md``; the equation numbers below refer to it.

Kinematics: a material point at distance ``x`` from the joint on section j sits at
``r = R + s_j x e_j + u_j(x) n_j`` with ``e_j = (cos theta_j, sin theta_j)``,
``n_j = (-sin theta_j, cos theta_j)``, ``s_j = -1`` for the aft section and ``+1`` for the
forward one, and ``u_j = sum_i phi_ji(x) eta_ji``.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from slenderflight.atmosphere import density_at, table_at, wind_at
from slenderflight.joints.law import EXACT
from slenderflight.joints.registry import law_energy, law_held, law_moment
from slenderflight.propulsion import burn_state

#: Largest number of generalised coordinates, 4 + 2 x 8 modes (the schema's bound on
#: ``n_modes``): the size of :func:`rhs_into`'s stack scratch.
MAX_DOF = 20


@njit(cache=True)
def mass_matrix_and_forces(t, y, thrust_on, p, region=EXACT, memory=0.0):
    """Mass matrix ``M(q)`` and generalised force ``f = Q - h(q, q_dot) - dV/dq``.

    Parameters
    ----------
    t : float
        Time [s] (enters only through the thrust misalignment).
    y : ndarray
        State ``(q, q_dot)`` laid out as in :mod:`slenderflight.state`.
    thrust_on : float
        1.0 during the burn, 0.0 after.
    p : ModelArrays
        Assembled model.
    region : int
        The joint region whose law holds (:func:`slenderflight.joints.joint_moment`); by
        default the law is taken from the deflection.
    memory : float
        The joint law's memory (a hysteretic element's slider position [rad]).
    (A stuck joint's constraint is applied by :func:`rhs_into`, not here.)
    """
    nd = 4 + p.n_modes[0] + p.n_modes[1]
    # the state's dtype: float, or complex for the complex-step linearisation
    mass = np.zeros((nd, nd), dtype=y.dtype)
    f = np.zeros(nd, dtype=y.dtype)
    _fill(t, y, thrust_on, p, mass, f, region, memory)
    return mass, f


@njit(cache=True, inline="always")
def _fill(t, y, thrust_on, p, mass, f, region, memory):
    """Write ``M(q)`` into ``mass`` and add ``f`` to ``f`` (zero on entry). Only the lower
    triangle of ``mass`` must be zero on entry; every entry of it that is not structurally
    zero is assigned.

    Inlined into its callers (at Numba IR level): a call that passes the
    :class:`~slenderflight.assembly.ModelArrays` copies the whole tuple and, in a function
    compiled with reference counting, costs an atomic increment and decrement for each of
    its ~30 arrays (see ``docs/performance.md``, "Right-hand side cost").
    """
    n0 = p.n_modes[0]
    nd = f.size
    q = y[:nd]
    qd = y[nd:]
    # the joint's velocity through the air: the ground velocity less the wind there
    vx = qd[0]
    if p.wind_on > 0.0:
        vx = qd[0] - wind_at(q[1].real, p.wind_altitude, p.wind_speed)
    vy = qd[1]
    g = p.gravity
    rho = p.aero_on * density_at(
        q[1].real, p.atmosphere_altitude, p.atmosphere_density, p.atmosphere_scale_height
    )
    qs = 0.5 * rho * p.reference_area
    # the motor at t: thrust, unburnt propellant fraction mu and its rate (section 6)
    force = 0.0
    mu = 0.0
    mu_dot = 0.0
    if thrust_on > 0.0 or p.prop_on > 0.0:
        force, mu, mu_dot = burn_state(t, p.thrust_table, p.total_impulse)
        mu = mu * p.prop_on
    speed = 0.0 * vx  # the speed through the air, for the drag and the Mach number
    mach = 0.0 * vx
    if p.drag_on > 0.0 or p.mach_on > 0.0:
        speed = np.sqrt(vx * vx + vy * vy)
        if p.mach_on > 0.0:
            mach = speed / density_at(q[1].real, p.sound_altitude, p.sound_speed, np.inf)
    m_total = p.mass[0] + p.mass[1] + mu * (p.prop_scalars[0, 0] + p.prop_scalars[0, 1])
    mass[0, 0] = m_total
    mass[1, 1] = m_total
    f[1] -= g * m_total
    off = 4
    for j in range(2):
        n = p.n_modes[j]
        sg = p.side[j]
        k = 2 + j
        th = q[k]
        thd = qd[k]
        c = np.cos(th)
        s = np.sin(th)
        gm = p.first_moment[j] + mu * p.prop_scalars[1, j]
        # modal sums
        ie = 0.0  # int u dm
        ied = 0.0  # int u_dot dm
        e_m_e = 0.0  # eta' M eta
        e_m_ed = 0.0  # eta' M eta_dot
        r_eta = 0.0
        s_eta = 0.0
        p_etad = 0.0
        q_etad = 0.0
        for i in range(n):
            ei = q[off + i]
            edi = qd[off + i]
            mi = p.modal_inertia[j, i] + mu * p.prop_modal[0, j, i]
            ie += mi * ei
            ied += mi * edi
            r_eta += p.lift_slope[j, i] * ei
            s_eta += p.lift_x_slope[j, i] * ei
            p_etad += p.lift_phi[j, i] * edi
            q_etad += p.lift_x_phi[j, i] * edi
            for m in range(n):
                e_m_ed += ei * _modal_mass(p, j, i, m, mu) * qd[off + m]
        # mass matrix (Eq. M1)
        mass[0, k] = -sg * gm * s - ie * c
        mass[1, k] = sg * gm * c - ie * s
        mass[k, 0] = mass[0, k]
        mass[k, 1] = mass[1, k]
        for i in range(n):
            a = off + i
            mi = p.modal_inertia[j, i] + mu * p.prop_modal[0, j, i]
            mass[0, a] = -s * mi
            mass[1, a] = c * mi
            mass[k, a] = sg * (p.modal_moment[j, i] + mu * p.prop_modal[1, j, i])
            mass[a, 0] = mass[0, a]
            mass[a, 1] = mass[1, a]
            mass[a, k] = mass[k, a]
            for m in range(n):
                mass[a, off + m] = _modal_mass(p, j, i, m, mu)
        # centripetal and Coriolis terms, moved to the right (Eq. H)
        f[0] += thd * thd * (sg * gm * c - ie * s) + 2.0 * thd * ied * c
        f[1] += thd * thd * (sg * gm * s + ie * c) + 2.0 * thd * ied * s
        f[k] -= 2.0 * thd * e_m_ed
        # gravity (Eq. G)
        f[k] -= g * (sg * gm * c - ie * s)
        # aerodynamics, quasi-steady strips (Eq. A); with Mach-dependent lift slopes the
        # section's slopes scale by its factor at the flight's Mach number
        qs_j = qs
        if p.mach_on > 0.0:
            qs_j = qs * table_at(mach, p.lift_mach, p.lift_scale, j)
        u_ax = vx * c + vy * s
        v_n = -vx * s + vy * c
        uu = u_ax * u_ax
        normal = qs_j * (
            uu * sg * r_eta - u_ax * (v_n * p.lift[j] + sg * thd * p.lift_moment[j] + p_etad)
        )
        moment = qs_j * (
            uu * sg * s_eta
            - u_ax * (v_n * p.lift_moment[j] + sg * thd * p.lift_inertia[j] + q_etad)
        )
        if p.gust_on > 0.0:  # the gusts' normal air speed along the body (section 5)
            normal_g, moment_g = _gust_loads(q, p, j, off, qs_j * u_ax, f)
            normal += normal_g
            moment += moment_g
        f[0] -= normal * s
        f[1] += normal * c
        f[k] += sg * moment
        for i in range(n):
            a = off + i
            m_eta = 0.0
            u_eta = 0.0
            t_etad = 0.0
            k_eta = 0.0
            for m in range(n):
                m_eta += _modal_mass(p, j, i, m, mu) * q[off + m]
                u_eta += p.lift_phi_slope[j, i, m] * q[off + m]
                t_etad += p.lift_phi_phi[j, i, m] * qd[off + m]
                k_eta += p.modal_stiff[j, i, m] * q[off + m] + p.modal_damp[j, i, m] * qd[off + m]
            e_m_e += q[a] * m_eta
            mi = p.modal_inertia[j, i] + mu * p.prop_modal[0, j, i]
            f[a] += thd * thd * m_eta - k_eta - g * c * mi
            f[a] += qs_j * (
                uu * sg * u_eta
                - u_ax * (v_n * p.lift_phi[j, i] + sg * thd * p.lift_x_phi[j, i] + t_etad)
            )
        # I_o + eta' M eta, summed in the modal loop
        mass[k, k] = p.second_moment[j] + mu * p.prop_scalars[2, j] + e_m_e
        off += n
    # zero-lift drag at the joint, against the joint velocity; CD by Mach from its table
    if p.drag_on > 0.0:
        cd = p.drag_cd[0, 0] + 0.0 * mach
        if p.mach_on > 0.0:
            cd = table_at(mach, p.drag_mach, p.drag_cd, 0)
        f[0] -= qs * cd * speed * vx
        f[1] -= qs * cd * speed * vy
    # the joint's law and its damper (acts +M on theta1, -M on theta2)
    delta = q[3] - q[2] - p.joint_offset
    rate = qd[3] - qd[2]
    m_joint, m_contact, m_slider = law_moment(
        p.joint_kind, delta, rate, p.joint_table, p.joint_params, region, memory
    )
    m_joint += p.joint_damping * rate
    m_joint += m_contact
    m_joint += m_slider
    f[2] += m_joint
    f[3] -= m_joint
    # follower thrust at the tail of the aft section (Eq. T)
    if thrust_on > 0.0:
        sg = p.side[0]
        u_tip = 0.0
        slope_tip = 0.0
        for i in range(n0):
            u_tip += p.tip_phi[0, i] * q[4 + i]
            slope_tip += p.tip_slope[0, i] * q[4 + i]
        rel = sg * slope_tip + p.misalignment_amplitude * np.sin(p.misalignment_frequency * t)
        th3 = q[2] + rel
        f[0] += force * np.cos(th3)
        f[1] += force * np.sin(th3)
        f[2] += sg * p.length[0] * force * np.sin(rel) - u_tip * force * np.cos(rel)
        for i in range(n0):
            f[4 + i] += p.tip_phi[0, i] * force * np.sin(rel)
        # the mass leaving during the burn (section 6): the propellant's momentum and the
        # exhaust's at the nozzle
        if p.prop_on > 0.0:
            _burn_terms(y, p, f, -mu_dot)


@njit(cache=True, inline="always")
def _gust_loads(q, p, j, off, scale, f):
    """Section j's normal force and moment about the joint (as ``normal`` and ``moment`` in
    :func:`_fill`) of the gusts' air speed normal to it, ``scale * int L W_n dx`` with
    ``scale = 1/2 rho S U``, and its modal forces, added to ``f`` (section 5). Each strip
    sits at ``R + s x e`` (its deflection left out of where it meets the gust) and sees the
    air speed of every gust there: the convection delay along the body is in the geometry."""
    sg = p.side[j]
    c = np.cos(q[2 + j].real)
    s = np.sin(q[2 + j].real)
    x0 = q[0].real
    y0 = q[1].real
    # the body's extent along each gust's coordinate: skip gusts it does not touch
    length = p.length[j]
    normal = 0.0 * scale
    moment = 0.0 * scale
    n = p.n_modes[j]
    for g in range(p.gusts.shape[1]):
        z0 = y0 if p.gusts[4, g] > 0.0 else x0
        dz = sg * (s if p.gusts[4, g] > 0.0 else c)
        lo = min(z0, z0 + dz * length)
        hi = max(z0, z0 + dz * length)
        start = p.gusts[0, g]
        span = p.gusts[1, g]
        if hi < start or lo > start + span:
            continue
        # the air speed normal to the section: W . n_j = W sin(direction - theta_j)
        w_n = 0.5 * p.gusts[2, g] * np.sin(p.gusts[3, g] - q[2 + j])
        for i_s in range(p.strips.shape[2]):
            x = p.strips[0, j, i_s]
            r = (z0 + dz * x - start) / span
            if r <= 0.0 or r >= 1.0:
                continue
            load = p.strips[1, j, i_s] * w_n * (1.0 - np.cos(2.0 * np.pi * r))
            normal += scale * load
            moment += scale * x * load
            for i in range(n):
                f[off + i] += scale * p.strip_phi[j, i, i_s] * load
    return normal, moment


@njit(cache=True, inline="always")
def _modal_mass(p, j, i, m, mu):
    """Entry (i, m) of section j's modal mass matrix with the fraction mu of its propellant."""
    return p.modal_mass[j, i, m] + mu * p.prop_modal_mass[j, i, m]


@njit(cache=True, inline="always")
def _burn_terms(y, p, f, rate):
    """Add the variable-mass forces to ``f`` while the propellant burns at ``rate`` = -dmu/dt
    (docs/model.md, section 6): ``+rate M_p(q) q_dot`` (the momentum the burnt propellant
    had, with ``M_p`` the whole grain's mass matrix) and ``-m_dot J_e^T v_e`` (the exhaust
    leaving the nozzle at the tail with the tail's velocity; the rest of its momentum is the
    thrust), ``m_dot = rate * m_p``."""
    nd = f.size
    q = y[:nd]
    qd = y[nd:]
    vx = qd[0]
    vy = qd[1]
    m_p = p.prop_scalars[0, 0] + p.prop_scalars[0, 1]
    f[0] += rate * m_p * vx
    f[1] += rate * m_p * vy
    off = 4
    for j in range(2):
        n = p.n_modes[j]
        sg = p.side[j]
        k = 2 + j
        thd = qd[k]
        c = np.cos(q[k])
        s = np.sin(q[k])
        ie = 0.0
        ied = 0.0
        e_m_e = 0.0
        a_eta = 0.0
        for i in range(n):
            ie += p.prop_modal[0, j, i] * q[off + i]
            ied += p.prop_modal[0, j, i] * qd[off + i]
            a_eta += p.prop_modal[1, j, i] * qd[off + i]
            for m in range(n):
                e_m_e += q[off + i] * p.prop_modal_mass[j, i, m] * q[off + m]
        # column theta_j of M_R: s G n - (I.eta) e
        ax = -sg * p.prop_scalars[1, j] * s - ie * c
        ay = sg * p.prop_scalars[1, j] * c - ie * s
        v_n = -vx * s + vy * c
        f[0] += rate * (thd * ax - s * ied)
        f[1] += rate * (thd * ay + c * ied)
        f[k] += rate * (ax * vx + ay * vy + thd * (p.prop_scalars[2, j] + e_m_e) + sg * a_eta)
        for i in range(n):
            a = off + i
            row = p.prop_modal[0, j, i] * v_n + sg * p.prop_modal[1, j, i] * thd
            for m in range(n):
                row += p.prop_modal_mass[j, i, m] * qd[off + m]
            f[a] += rate * row
        off += n
    # the exhaust: -m_dot v_e at the tail of the aft section
    n0 = p.n_modes[0]
    sg = p.side[0]
    c = np.cos(q[2])
    s = np.sin(q[2])
    u_tip = 0.0
    ud_tip = 0.0
    for i in range(n0):
        u_tip += p.tip_phi[0, i] * q[4 + i]
        ud_tip += p.tip_phi[0, i] * qd[4 + i]
    # d r_tail / d theta1 = s L n - u e
    dx = -sg * p.length[0] * s - u_tip * c
    dy = sg * p.length[0] * c - u_tip * s
    vex = vx + qd[2] * dx - s * ud_tip
    vey = vy + qd[2] * dy + c * ud_tip
    fx = -rate * m_p * vex
    fy = -rate * m_p * vey
    f[0] += fx
    f[1] += fy
    f[2] += fx * dx + fy * dy
    f_n = -fx * s + fy * c
    for i in range(n0):
        f[4 + i] += p.tip_phi[0, i] * f_n
    # the gas on its way from the grain to the nozzle: the Lagrangian's term linear in the
    # rates, m_dot int w t . r_dot dx (t the deflected axis towards the tail), moved to the
    # right as d/dt dT/dq_dot - dT/dq at fixed m_dot (section 6.1)
    mdot = rate * m_p
    w0 = p.gas_flow[3, 0]
    thd = qd[2]
    e_v = vx * c + vy * s
    n_v = -vx * s + vy * c
    eta_b = 0.0
    etad_b = 0.0
    etad_ca = 0.0
    for i in range(n0):
        eta_b += q[4 + i] * p.gas_flow[1, i]
        etad_b += qd[4 + i] * p.gas_flow[1, i]
        etad_ca += qd[4 + i] * (p.gas_flow[2, i] - p.gas_flow[0, i])
    # R: -(s W0 thd n + etad.B n - eta.B thd e)
    along_n = sg * w0 * thd + etad_b
    f[0] -= mdot * (-along_n * s - eta_b * thd * c)
    f[1] -= mdot * (along_n * c - eta_b * thd * s)
    # theta1: -s etad.(C - A) + s W0 (n.V) - eta.B (e.V)
    f[2] += mdot * (-sg * etad_ca + sg * w0 * n_v - eta_b * e_v)
    # modes: s thd (C_i - A_i) + (n.V) B_i + ((D - D^T) eta_dot)_i
    for i in range(n0):
        gyro = 0.0
        for k in range(n0):
            gyro += (p.gas_flow_d[i, k] - p.gas_flow_d[k, i]) * qd[4 + k]
        f[4 + i] += mdot * (
            sg * thd * (p.gas_flow[2, i] - p.gas_flow[0, i]) + n_v * p.gas_flow[1, i] + gyro
        )


@njit(cache=True)
def solve_mass(mass, f):
    """Solve ``mass x = f`` in place by Cholesky, ``mass = L L^T``; returns ``f`` (now x).

    The mass matrix is symmetric and positive definite (it is the kinetic energy's Hessian),
    so no pivoting is needed. Only the lower triangle is read; it is overwritten by ``L``.
    No complex conjugate is taken, so for a complex state the factorisation is the analytic
    continuation of the real one and the complex-step derivative stays exact. For the
    matrices here (at most a few tens of rows) this loop is several times faster than a
    LAPACK call through ``np.linalg.solve``, whose copies and checks dominate at this size.
    """
    return _cholesky_solve(mass, f)


@njit(cache=True, inline="always")
def _cholesky_solve(mass, f):
    """:func:`solve_mass`, inlined into :func:`rhs_into`."""
    n = f.size
    for j in range(n):
        d = mass[j, j]
        for k in range(j):
            d -= mass[j, k] * mass[j, k]
        d = np.sqrt(d)
        mass[j, j] = d
        for i in range(j + 1, n):
            s = mass[i, j]
            for k in range(j):
                s -= mass[i, k] * mass[j, k]
            mass[i, j] = s / d
    for i in range(n):  # L z = f
        s = f[i]
        for k in range(i):
            s -= mass[i, k] * f[k]
        f[i] = s / mass[i, i]
    for i in range(n - 1, -1, -1):  # L^T x = z
        s = f[i]
        for k in range(i + 1, n):
            s -= mass[k, i] * f[k]
        f[i] = s / mass[i, i]
    return f


@intrinsic
def _stack_scratch(typingctx, like):
    """A C-contiguous 1-D array of ``MAX_DOF * (MAX_DOF + 1)`` elements of ``like``'s dtype
    in the stack frame of the calling function, uninitialised, with no reference count."""
    n = MAX_DOF * (MAX_DOF + 1)
    arrty = types.Array(like.dtype, 1, "C")

    def codegen(context, builder, signature, args):
        data = cgutils.alloca_once(builder, context.get_data_type(like.dtype), size=n)
        ary = context.make_array(arrty)(context, builder)
        itemsize = context.get_abi_sizeof(context.get_data_type(like.dtype))
        intp = context.get_value_type(types.intp)
        context.populate_array(
            ary,
            data=data,
            shape=[ir.Constant(intp, n)],
            strides=[ir.Constant(intp, itemsize)],
            itemsize=ir.Constant(intp, itemsize),
            meminfo=None,
        )
        return ary._getvalue()

    return arrty(like), codegen


@intrinsic
def _new_reference(typingctx, ary):
    """Count one more reference to ``ary`` (what a caller owns in a returned array), done by
    hand because :func:`rhs_into` is compiled without Numba's reference counting."""
    if not isinstance(ary, types.Array):
        return None

    def codegen(context, builder, signature, args):
        meminfo = context.make_array(ary)(context, builder, value=args[0]).meminfo
        with builder.if_then(cgutils.is_not_null(builder, meminfo), likely=True):
            refct = builder.bitcast(meminfo, ir.IntType(64).as_pointer())
            builder.atomic_rmw("add", refct, ir.Constant(ir.IntType(64), 1), "monotonic")
        return context.get_dummy_value()

    return types.none(ary), codegen


@njit(cache=True, _nrt=False)
def rhs_into(t, y, thrust_on, p, out, region=EXACT, memory=0.0):
    """:func:`rhs` written into ``out`` (the integrators' stage rows; no allocation).

    Compiled without Numba's reference counting (``_nrt=False``, a private Numba option):
    with it, every call cost an atomic increment and decrement for each of the ~30 arrays
    of the model and the state, half or more of the whole call at up to 3 modes. So nothing
    here may allocate; ``M`` and ``f`` live in this function's stack frame, and the one
    reference a caller owns in the returned ``out`` is counted by hand. Functions it calls
    are compiled the same way (only the joint law's scalar functions).
    """
    nd = 4 + p.n_modes[0] + p.n_modes[1]
    if nd > MAX_DOF:
        raise ValueError("rhs_into: more than MAX_DOF generalised coordinates")
    scratch = _stack_scratch(y)
    mass = scratch[: nd * nd].reshape((nd, nd))
    f = scratch[nd * nd : nd * nd + nd]
    for i in range(nd):
        f[i] = 0.0
        for k in range(i + 1):
            mass[i, k] = 0.0
    _fill(t, y, thrust_on, p, mass, f, region, memory)
    # a joint its law holds (rigid, or stuck by friction): the constraint theta2'' = theta1''
    held = law_held(p.joint_kind, region, p.joint_params)
    if held:
        _constrain_rigid_joint(mass, f)
    _cholesky_solve(mass, f)
    if held:
        f[3] = f[2]
    for i in range(nd):
        out[i] = y[nd + i]
        out[nd + i] = f[i]
    _new_reference(out)
    return out


@njit(cache=True, inline="always")
def _constrain_rigid_joint(mass, f):
    """The rigid joint theta2 = theta1 (docs/model.md, section 4): with ``q = T q_r`` (the
    coordinate theta2 replaced by theta1) the equations are ``T^T M T q_r'' = T^T f``; row
    and column 3 of the lower triangle are folded into 2 and left as an identity row with a
    zero force, so the solve gives theta1'' in row 2 (copied to theta2'' by the caller). The
    joint's internal moment cancels in ``f[2] + f[3]``."""
    nd = f.size
    mass[2, 2] += 2.0 * mass[3, 2] + mass[3, 3]
    for i in range(2):
        mass[2, i] += mass[3, i]
    for a in range(4, nd):
        mass[a, 2] += mass[a, 3]
        mass[a, 3] = 0.0
    for i in range(3):
        mass[3, i] = 0.0
    mass[3, 3] = 1.0
    f[2] += f[3]
    f[3] = 0.0


@njit(cache=True)
def rhs(t, y, thrust_on, p, region=EXACT, memory=0.0):
    """First-order right-hand side ``y_dot = (q_dot, M^-1 f)`` (``region`` and ``memory``
    as in :func:`mass_matrix_and_forces`; friction holding the joint in ``region`` adds the
    constraint ``theta2'' = theta1''``)."""
    return rhs_into(t, y, thrust_on, p, np.empty_like(y), region, memory)


@njit(cache=True)
def mechanical_energy(y, p, t=0.0):
    """Kinetic + elastic + joint + gravitational energy [J] (the conserved quantity
    when aerodynamics, thrust and damping are off), with the propellant left at ``t``."""
    mass, _ = mass_matrix_and_forces(t, y, 0.0, p)
    nd = mass.shape[0]
    qd = y[nd:]
    energy = 0.5 * qd @ (mass @ qd)
    g = p.gravity
    mu = p.prop_on * burn_state(t, p.thrust_table, p.total_impulse)[1]
    energy += (
        g * (p.mass[0] + p.mass[1] + mu * (p.prop_scalars[0, 0] + p.prop_scalars[0, 1])) * y[1]
    )
    off = 4
    for j in range(2):
        n = p.n_modes[j]
        th = y[2 + j]
        ie = 0.0
        for i in range(n):
            ie += (p.modal_inertia[j, i] + mu * p.prop_modal[0, j, i]) * y[off + i]
            for m in range(n):
                energy += 0.5 * y[off + i] * p.modal_stiff[j, i, m] * y[off + m]
        gm = p.first_moment[j] + mu * p.prop_scalars[1, j]
        energy += g * (p.side[j] * gm * np.sin(th) + ie * np.cos(th))
        off += n
    delta = y[3] - y[2] - p.joint_offset
    energy += law_energy(p.joint_kind, delta, p.joint_table, p.joint_params, 0.0)
    return energy
