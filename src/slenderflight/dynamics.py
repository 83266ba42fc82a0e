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
from numba.extending import intrinsic, overload

from slenderflight.atmosphere import density_at, table_at, wind_at
from slenderflight.joints.law import EXACT
from slenderflight.joints.registry import law_energy, law_held, law_moment
from slenderflight.propulsion import burn_state

#: Largest number of sections of a chain.
MAX_SECTIONS = 8
#: Largest number of generalised coordinates, 2 + 8 x (1 + 8 modes) (the schema's bounds on
#: the sections and ``n_modes``): with them the size of :func:`rhs_into`'s stack scratch.
MAX_DOF = 2 + MAX_SECTIONS * 9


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
    region : int or ndarray
        The joints' regions whose laws hold (:func:`slenderflight.joints.joint_moment`), one
        per joint, or one for all; by default each law is taken from its deflection.
    memory : float or ndarray
        The joint laws' memories (a hysteretic element's slider position [rad]), one per
        joint or one for all.
    (A held joint's constraint is applied by :func:`rhs_into`, not here.)
    """
    nd = n_coordinates(p)
    # the state's dtype: float, or complex for the complex-step linearisation
    mass = np.zeros((nd, nd), dtype=y.dtype)
    f = np.zeros(nd, dtype=y.dtype)
    work = np.zeros(CHAIN_ROWS * p.n_modes.size, dtype=y.dtype)
    _fill(t, y, thrust_on, p, mass, f, region, memory, work)
    for i in range(nd):  # _fill owns the lower triangle: mirror it
        for k in range(i + 1, nd):
            mass[i, k] = mass[k, i]
    return mass, f


@njit(cache=True, inline="always")
def n_coordinates(p):
    """The number of generalised coordinates: ``X, Y``, one pitch per section, the modes."""
    nd = 2 + p.n_modes.size
    for j in range(p.n_modes.size):
        nd += p.n_modes[j]
    return nd


def at(value, k):
    """Joint ``k``'s entry of a per-joint ``value``: ``value[k]`` of an array, the value
    itself of a scalar (one region or memory for every joint)."""
    return value[k] if np.ndim(value) else value


@overload(at, inline="always")
def _at(value, k):
    if isinstance(value, types.Array):
        return lambda value, k: value[k]
    return lambda value, k: value


def with_entry(value, k, entry):
    """A per-joint ``value`` with joint ``k``'s entry replaced by ``entry``: a copy of an
    array, ``entry`` itself for a scalar (one value for every joint)."""
    if np.ndim(value):
        out = np.array(value)
        out[k] = entry
        return out
    return entry


@overload(with_entry)
def _with_entry(value, k, entry):
    if isinstance(value, types.Array):

        def impl(value, k, entry):
            out = value.copy()
            out[k] = entry
            return out

        return impl
    return lambda value, k, entry: entry


@njit(cache=True, inline="always")
def _fill(t, y, thrust_on, p, mass, f, region, memory, work):
    """Write ``M(q)``'s lower triangle into ``mass`` and add ``f`` to ``f`` (both zero on
    entry, the lower triangle of ``mass`` at least); ``work`` holds :data:`CHAIN_ROWS`
    entries per section.

    The chain (docs/model.md, section 2): sections 0 and 1 are clamped at the reference
    point ``R = (X, Y)``, each further section ``j`` at the tip of section ``j - 1``. Each
    section is filled as a free flexible body in its own coordinates (its clamp point
    ``P_j``, ``theta_j``, ``eta_j``), with the air velocity of its clamp point; a section
    beyond the first two is then mapped onto ``q`` through ``P_j``'s dependence on the
    inner sections' pitches and tip deflections (``M = sum T' M_j T``,
    ``f = sum T' (f_j - M_j[:, P] beta_j)``, ``beta_j`` the part of ``P_j``'s acceleration
    quadratic in the rates). For two sections the mapping is empty and the operations are
    those of the two-section model.

    Inlined into its callers (at Numba IR level): a call that passes the
    :class:`~slenderflight.assembly.ModelArrays` copies the whole tuple and, in a function
    compiled with reference counting, costs an atomic increment and decrement for each of
    its ~30 arrays (see ``docs/performance.md``, "Right-hand side cost").
    """
    n_sec = p.n_modes.size
    n0 = p.n_modes[0]
    nd = f.size
    q = y[:nd]
    qd = y[nd:]
    # the reference point's velocity through the air: the ground velocity less the wind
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
    m_total = _total_mass(p, mu)
    mass[0, 0] = m_total
    mass[1, 1] = m_total
    f[1] -= g * m_total
    # the clamp point of the section being filled, from R: position, velocity, and the
    # part of its acceleration quadratic in the rates
    px = 0.0 * vx
    py = 0.0 * vx
    pvx = 0.0 * vx
    pvy = 0.0 * vx
    bx = 0.0 * vx
    by = 0.0 * vx
    off = 2 + n_sec
    for j in range(n_sec):
        n = p.n_modes[j]
        sg = p.side[j]
        k = 2 + j
        th = q[k]
        thd = qd[k]
        c = np.cos(th)
        s = np.sin(th)
        if j >= 2:  # hung on the tip of section j - 1 (its chain rows, written below)
            i0 = CHAIN_ROWS * (j - 1)
            ci, si, ui, udi, thi = work[i0], work[i0 + 1], work[i0 + 2], work[i0 + 3], work[i0 + 4]
            li = p.side[j - 1] * p.length[j - 1]
            # w = s L e + u n, its rate thd (s L n - u e) + u_dot n
            px += li * ci - ui * si
            py += li * si + ui * ci
            ax = -li * si - ui * ci
            ay = li * ci - ui * si
            pvx += thi * ax - udi * si
            pvy += thi * ay + udi * ci
            # b = -thd^2 w - 2 thd u_dot e
            bx += -thi * thi * (li * ci - ui * si) - 2.0 * thi * udi * ci
            by += -thi * thi * (li * si + ui * ci) - 2.0 * thi * udi * si
        vxj = vx + pvx
        vyj = vy + pvy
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
        mass[k, 0] = -sg * gm * s - ie * c
        mass[k, 1] = sg * gm * c - ie * s
        for i in range(n):
            a = off + i
            mi = p.modal_inertia[j, i] + mu * p.prop_modal[0, j, i]
            mass[a, 0] = -s * mi
            mass[a, 1] = c * mi
            mass[a, k] = sg * (p.modal_moment[j, i] + mu * p.prop_modal[1, j, i])
            for m in range(i + 1):
                mass[a, off + m] = _modal_mass(p, j, i, m, mu)
        # centripetal and Coriolis terms, moved to the right (Eq. H); the clamp point's
        # force of a section beyond the first two is kept apart (fpx, fpy) to be mapped
        fpx = thd * thd * (sg * gm * c - ie * s) + 2.0 * thd * ied * c
        fpy = thd * thd * (sg * gm * s + ie * c) + 2.0 * thd * ied * s
        if j < 2:
            f[0] += fpx
            f[1] += fpy
        f[k] -= 2.0 * thd * e_m_ed
        # gravity (Eq. G)
        f[k] -= g * (sg * gm * c - ie * s)
        # aerodynamics, quasi-steady strips (Eq. A); with Mach-dependent lift slopes the
        # section's slopes scale by its factor at the flight's Mach number
        qs_j = qs
        if p.mach_on > 0.0:
            qs_j = qs * table_at(mach, p.lift_mach, p.lift_scale, j)
        u_ax = vxj * c + vyj * s
        v_n = -vxj * s + vyj * c
        uu = u_ax * u_ax
        normal = qs_j * (
            uu * sg * r_eta - u_ax * (v_n * p.lift[j] + sg * thd * p.lift_moment[j] + p_etad)
        )
        moment = qs_j * (
            uu * sg * s_eta
            - u_ax * (v_n * p.lift_moment[j] + sg * thd * p.lift_inertia[j] + q_etad)
        )
        if p.gust_on > 0.0:  # the gusts' normal air speed along the body (section 5)
            normal_g, moment_g = _gust_loads(q, p, j, off, qs_j * u_ax, f, px.real, py.real)
            normal += normal_g
            moment += moment_g
        if j < 2:
            f[0] -= normal * s
            f[1] += normal * c
        else:
            fpx = fpx - normal * s
            fpy = fpy + normal * c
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
        if 1 <= j < n_sec - 1:  # a section hangs on this one's tip: its chain rows
            u_tip = 0.0 * vx
            ud_tip = 0.0 * vx
            for i in range(n):
                u_tip += p.tip_phi[j, i] * q[off + i]
                ud_tip += p.tip_phi[j, i] * qd[off + i]
            w0 = CHAIN_ROWS * j
            work[w0] = c
            work[w0 + 1] = s
            work[w0 + 2] = u_tip
            work[w0 + 3] = ud_tip
            work[w0 + 4] = thd
        if j >= 2:
            m_j = p.mass[j] + mu * p.prop_scalars[0, j]
            _map_section(p, mass, f, work, j, off, m_j, fpx, fpy, bx, by)
        off += n
    # zero-lift drag at the reference point, against its velocity; CD by Mach from its table
    if p.drag_on > 0.0:
        cd = p.drag_cd[0, 0] + 0.0 * mach
        if p.mach_on > 0.0:
            cd = table_at(mach, p.drag_mach, p.drag_cd, 0)
        f[0] -= qs * cd * speed * vx
        f[1] -= qs * cd * speed * vy
    # the joints' laws and their dampers: joint k acts +M on its aft side's tangent
    # (theta_k, and the tip slope of section k beyond the first joint), -M on theta_k+1
    eta = 2 + n_sec
    for kj in range(n_sec - 1):
        ka = 2 + kj
        # beyond the first joint the aft side is section kj's tip: its slope turns the seat
        delta = joint_deflection(y, p, kj)
        rate = joint_rate(y, p, kj)
        m_joint, m_contact, m_slider = law_moment(
            p.joint_kinds[kj],
            delta,
            rate,
            p.joint_tables[kj],
            p.joint_parameters[kj],
            at(region, kj),
            at(memory, kj),
        )
        m_joint += p.joint_dampings[kj] * rate
        m_joint += m_contact
        m_joint += m_slider
        f[ka] += m_joint
        f[ka + 1] -= m_joint
        if kj >= 1:
            sg = p.side[kj]
            for i in range(p.n_modes[kj]):
                f[eta + i] += m_joint * sg * p.tip_slope[kj, i]
        eta += p.n_modes[kj]
    # follower thrust at the tail of the aft section (Eq. T)
    if thrust_on > 0.0:
        e0 = 2 + n_sec
        sg = p.side[0]
        u_tip = 0.0
        slope_tip = 0.0
        for i in range(n0):
            u_tip += p.tip_phi[0, i] * q[e0 + i]
            slope_tip += p.tip_slope[0, i] * q[e0 + i]
        rel = sg * slope_tip + p.misalignment_amplitude * np.sin(p.misalignment_frequency * t)
        th3 = q[2] + rel
        f[0] += force * np.cos(th3)
        f[1] += force * np.sin(th3)
        f[2] += sg * p.length[0] * force * np.sin(rel) - u_tip * force * np.cos(rel)
        for i in range(n0):
            f[e0 + i] += p.tip_phi[0, i] * force * np.sin(rel)
        # the mass leaving during the burn (section 6): the propellant's momentum and the
        # exhaust's at the nozzle
        if p.prop_on > 0.0:
            _burn_terms(y, p, f, -mu_dot)


#: Entries of :func:`_fill`'s work array per section: cos and sin of its pitch, its tip's
#: deflection and rate, its pitch rate.
CHAIN_ROWS = 5


@njit(cache=True, inline="always")
def _total_mass(p, mu):
    """The vehicle's mass with the fraction ``mu`` of its propellant (for two sections the
    sum is the two-section model's, in its order)."""
    dry = p.mass[0]
    grain = p.prop_scalars[0, 0]
    for j in range(1, p.n_modes.size):
        dry = dry + p.mass[j]
        grain = grain + p.prop_scalars[0, j]
    return dry + mu * grain


@njit(cache=True, inline="always")
def _map_section(p, mass, f, work, j, off, m_j, fx, fy, bx, by):
    """Map section ``j`` (beyond the first two), just filled in its own coordinates, onto
    the chain's (``_fill``'s doc): its clamp point ``P_j`` moves with the pitches and tip
    deflections of sections ``1 .. j - 1``, ``dP_j = dR + sum_i (a_i dtheta_i +
    phi_i(L) n_i deta_i)`` with ``a_i = s_i L_i n_i - u_i(L) e_i``.

    On entry the rows of ``R`` hold section ``j``'s own terms (its ``M[P, .]`` in the
    columns of its coordinates, its mass in ``M[R, R]`` and its gravity in ``f[R]``), and
    ``(fx, fy)`` is its clamp point's other force, not yet added."""
    k = 2 + j
    n = p.n_modes[j]
    # the force on P_j less the inertia of its quadratic acceleration: R's rows (which
    # have its gravity already), and with its gravity every coordinate that moves P_j
    ex = fx - m_j * bx
    ey = fy - m_j * by
    f[0] += ex
    f[1] += ey
    ey = ey - p.gravity * m_j
    # section j's own rows: -M[row, P] beta
    f[k] -= mass[k, 0] * bx + mass[k, 1] * by
    for i in range(n):
        f[off + i] -= mass[off + i, 0] * bx + mass[off + i, 1] * by
    # the coordinates of the inner sections 1 .. j-1 that move P_j: J_a . (F, M[P, b])
    ioff_i = 2 + p.n_modes.size + p.n_modes[0]
    for i in range(1, j):
        _map_coordinate(p, mass, f, work, i, 2 + i, -1, j, off, m_j, ex, ey)
        for m in range(p.n_modes[i]):
            _map_coordinate(p, mass, f, work, i, ioff_i + m, m, j, off, m_j, ex, ey)
        ioff_i += p.n_modes[i]


@njit(cache=True, inline="always")
def _jacobian(p, work, i, mode):
    """``dP/d coordinate`` of a point hung on section ``i``'s tip: ``a_i`` for its pitch
    (``mode = -1``), ``phi_im(L) n_i`` for its mode ``m``."""
    w = CHAIN_ROWS * i
    ci, si, ui = work[w], work[w + 1], work[w + 2]
    if mode < 0:
        li = p.side[i] * p.length[i]
        return -li * si - ui * ci, li * ci - ui * si
    phi = p.tip_phi[i, mode]
    return -phi * si + 0.0 * ui, phi * ci + 0.0 * ui


@njit(cache=True, inline="always")
def _map_coordinate(p, mass, f, work, i, a, mode, j, off, m_j, ex, ey):
    """Coordinate ``a`` (section ``i``'s pitch, ``mode = -1``, or its mode ``mode``) moves
    section ``j``'s clamp point by ``J_a``: add ``J_a . F`` to ``f[a]``, ``m_j J_a`` to
    ``M[R, a]``, ``J_a . M[P, b]`` to ``M[a, b]`` for section ``j``'s coordinates ``b``, and
    ``m_j J_a . J_a'`` to ``M[a, a']`` for the coordinates ``a' <= a`` of sections
    ``1 .. j-1`` (lower triangle)."""
    jx, jy = _jacobian(p, work, i, mode)
    f[a] += jx * ex + jy * ey
    mass[a, 0] += m_j * jx
    mass[a, 1] += m_j * jy
    k = 2 + j
    _add_lower(mass, a, k, jx * mass[k, 0] + jy * mass[k, 1])
    for m in range(p.n_modes[j]):
        b = off + m
        _add_lower(mass, a, b, jx * mass[b, 0] + jy * mass[b, 1])
    ioff = 2 + p.n_modes.size + p.n_modes[0]
    for i2 in range(1, j):
        a2 = 2 + i2
        if a2 <= a:
            kx, ky = _jacobian(p, work, i2, -1)
            mass[a, a2] += m_j * (jx * kx + jy * ky)
        for m in range(p.n_modes[i2]):
            a2 = ioff + m
            if a2 <= a:
                kx, ky = _jacobian(p, work, i2, m)
                mass[a, a2] += m_j * (jx * kx + jy * ky)
        ioff += p.n_modes[i2]


@njit(cache=True, inline="always")
def _add_lower(mass, a, b, value):
    """Add ``value`` to ``M[a, b]`` (and so ``M[b, a]``) in the lower triangle."""
    if a >= b:
        mass[a, b] += value
    else:
        mass[b, a] += value


@njit(cache=True, inline="always")
def _gust_loads(q, p, j, off, scale, f, px, py):
    """Section j's normal force and moment about its clamp point (as ``normal`` and
    ``moment`` in :func:`_fill`) of the gusts' air speed normal to it,
    ``scale * int L W_n dx`` with ``scale = 1/2 rho S U``, and its modal forces, added to
    ``f`` (section 5). Each strip sits at ``P + s x e`` (``P = R + (px, py)``, its deflection
    left out of where it meets the gust) and sees the air speed of every gust there: the
    convection delay along the body is in the geometry."""
    sg = p.side[j]
    c = np.cos(q[2 + j].real)
    s = np.sin(q[2 + j].real)
    x0 = q[0].real
    y0 = q[1].real
    if j >= 2:
        x0 += px
        y0 += py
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
    m_p = p.prop_scalars[0, 0]
    if p.n_modes.size > 1:  # the grain of the sections at R (one of them, in the case)
        m_p += p.prop_scalars[0, 1]
    f[0] += rate * m_p * vx
    f[1] += rate * m_p * vy
    e0 = 2 + p.n_modes.size
    off = e0
    for j in range(min(2, p.n_modes.size)):  # the grain is in the aft section, at R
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
        u_tip += p.tip_phi[0, i] * q[e0 + i]
        ud_tip += p.tip_phi[0, i] * qd[e0 + i]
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
        f[e0 + i] += p.tip_phi[0, i] * f_n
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
        eta_b += q[e0 + i] * p.gas_flow[1, i]
        etad_b += qd[e0 + i] * p.gas_flow[1, i]
        etad_ca += qd[e0 + i] * (p.gas_flow[2, i] - p.gas_flow[0, i])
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
            gyro += (p.gas_flow_d[i, k] - p.gas_flow_d[k, i]) * qd[e0 + k]
        f[e0 + i] += mdot * (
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
def _stack_scratch(typingctx, like, size):
    """A C-contiguous 1-D array of ``size`` elements of ``like``'s dtype in the stack frame
    of the calling function (a dynamic ``alloca``: the frame stays as small as the model
    needs, at most ``MAX_DOF * (MAX_DOF + 1) + CHAIN_ROWS * MAX_SECTIONS`` elements for
    ``M``, ``f`` and :func:`_fill`'s work), uninitialised, with no reference count."""
    arrty = types.Array(like.dtype, 1, "C")

    def codegen(context, builder, signature, args):
        n = args[1]
        data = builder.alloca(context.get_data_type(like.dtype), size=n)
        ary = context.make_array(arrty)(context, builder)
        itemsize = context.get_abi_sizeof(context.get_data_type(like.dtype))
        intp = context.get_value_type(types.intp)
        context.populate_array(
            ary,
            data=data,
            shape=[n],
            strides=[ir.Constant(intp, itemsize)],
            itemsize=ir.Constant(intp, itemsize),
            meminfo=None,
        )
        return ary._getvalue()

    return arrty(like, types.intp), codegen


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
    nd = n_coordinates(p)
    n_sec = p.n_modes.size
    if nd > MAX_DOF or n_sec > MAX_SECTIONS:
        raise ValueError("rhs_into: more than MAX_DOF coordinates or MAX_SECTIONS sections")
    scratch = _stack_scratch(y, nd * nd + nd + CHAIN_ROWS * n_sec)
    mass = scratch[: nd * nd].reshape((nd, nd))
    f = scratch[nd * nd : nd * nd + nd]
    work = scratch[nd * nd + nd : nd * nd + nd + CHAIN_ROWS * n_sec]
    for i in range(nd):
        f[i] = 0.0
        for k in range(i + 1):
            mass[i, k] = 0.0
    _fill(t, y, thrust_on, p, mass, f, region, memory, work)
    # the joints their laws hold (rigid, or stuck by friction): each the constraint
    # delta_k'' = 0, folded from the nose's joint aftwards
    n_held = 0
    for kj in range(n_sec - 2, -1, -1):
        if law_held(p.joint_kinds[kj], at(region, kj), p.joint_parameters[kj]):
            _fold_held_joint(p, mass, f, kj)
            n_held += 1
    _cholesky_solve(mass, f)
    if n_held:
        eta = 2 + n_sec
        for kj in range(n_sec - 1):
            if law_held(p.joint_kinds[kj], at(region, kj), p.joint_parameters[kj]):
                ka = 2 + kj
                f[ka + 1] = f[ka]
                if kj >= 1:
                    for i in range(p.n_modes[kj]):
                        f[ka + 1] += p.side[kj] * p.tip_slope[kj, i] * f[eta + i]
            eta += p.n_modes[kj]
    for i in range(nd):
        out[i] = y[nd + i]
        out[nd + i] = f[i]
    _new_reference(out)
    return out


@njit(cache=True, inline="always")
def _fold_held_joint(p, mass, f, kj):
    """Joint ``kj`` held (docs/model.md, section 4): its forward pitch ``theta_b`` follows
    its aft side, ``theta_b = u . q`` with ``u`` the unit vector of ``theta_a`` (``a = b -
    1``) plus, beyond the first joint, the aft section's tip slopes on its modes. With
    ``q = T q_r`` the equations are ``T' M T q_r'' = T' f``: row and column ``b`` of the
    lower triangle are folded into the coordinates of ``u`` and left as an identity row
    with a zero force, so the solve gives the others and :func:`rhs_into` rebuilds
    ``theta_b''``. The joint's internal moment cancels in the folded force."""
    nd = f.size
    a = 2 + kj
    b = a + 1
    n = p.n_modes[kj] if kj >= 1 else 0
    if n == 0:  # u = e_a: the two-section model's fold, in its order of operations
        mass[a, a] += 2.0 * mass[b, a] + mass[b, b]
        for i in range(a):
            mass[a, i] += mass[b, i]
        for c in range(b + 1, nd):
            mass[c, a] += mass[c, b]
            mass[c, b] = 0.0
        for i in range(b):
            mass[b, i] = 0.0
        mass[b, b] = 1.0
        f[a] += f[b]
        f[b] = 0.0
        return
    eta = 2 + p.n_modes.size
    for j in range(kj):
        eta += p.n_modes[j]
    sg = p.side[kj]
    mbb = mass[b, b]
    # M_r[c, d] = M[c, d] + u_c M[b, d] + M[c, b] u_d + u_c u_d M[b, b] (c, d != b): only
    # rows c in u's support change; row and column b are read before they are cleared
    for ic in range(n + 1):
        c = a if ic == 0 else eta + ic - 1
        uc = 1.0 if ic == 0 else sg * p.tip_slope[kj, ic - 1]
        for d in range(nd):
            if d == b:
                continue
            ud = 0.0
            if d == a:
                ud = 1.0
            elif eta <= d < eta + n:
                ud = sg * p.tip_slope[kj, d - eta]
            if (d == a or eta <= d < eta + n) and d > c:
                continue  # the pair is folded from d's row
            mbd = mass[b, d] if b >= d else mass[d, b]
            mcb = mass[c, b] if c >= b else mass[b, c]
            _add_lower(mass, c, d, uc * mbd + mcb * ud + uc * ud * mbb)
        f[c] += uc * f[b]
    for d in range(nd):
        if d < b:
            mass[b, d] = 0.0
        elif d > b:
            mass[d, b] = 0.0
    mass[b, b] = 1.0
    f[b] = 0.0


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
    n_sec = p.n_modes.size
    qd = y[nd:]
    energy = 0.5 * qd @ (mass @ qd)
    g = p.gravity
    mu = p.prop_on * burn_state(t, p.thrust_table, p.total_impulse)[1]
    energy += g * _total_mass(p, mu) * y[1]
    off = 2 + n_sec
    height = 0.0  # the section's clamp point above R
    for j in range(n_sec):
        n = p.n_modes[j]
        th = y[2 + j]
        ie = 0.0
        u_tip = 0.0
        for i in range(n):
            ie += (p.modal_inertia[j, i] + mu * p.prop_modal[0, j, i]) * y[off + i]
            u_tip += p.tip_phi[j, i] * y[off + i]
            for m in range(n):
                energy += 0.5 * y[off + i] * p.modal_stiff[j, i, m] * y[off + m]
        gm = p.first_moment[j] + mu * p.prop_scalars[1, j]
        energy += g * (p.side[j] * gm * np.sin(th) + ie * np.cos(th))
        if j >= 2:
            energy += g * (p.mass[j] + mu * p.prop_scalars[0, j]) * height
        if j >= 1:  # the next section hangs on this one's tip
            height += p.side[j] * p.length[j] * np.sin(th) + u_tip * np.cos(th)
        off += n
    for kj in range(n_sec - 1):
        delta = joint_deflection(y, p, kj)
        energy += law_energy(
            p.joint_kinds[kj], delta, p.joint_tables[kj], p.joint_parameters[kj], 0.0
        )
    return energy


@njit(cache=True, inline="always")
def joint_deflection(y, p, kj):
    """Joint ``kj``'s deflection ``delta = c_k . q - offset`` at state ``y``: its forward
    pitch less its aft side's tangent (:func:`joint_seat`), less the joint's neutral
    angle."""
    return (y[3 + kj] - joint_seat(y, p, kj, 0)) - p.joint_offsets[kj]


@njit(cache=True, inline="always")
def joint_rate(y, p, kj):
    """Joint ``kj``'s deflection rate ``c_k . q_dot`` at state ``y``."""
    nd = y.size // 2
    return y[nd + 3 + kj] - joint_seat(y, p, kj, nd)


@njit(cache=True, inline="always")
def joint_seat(y, p, kj, base):
    """The angle (``base = 0``) or its rate (``base`` the number of coordinates) of joint
    ``kj``'s aft side: its section's pitch and, beyond the first joint, the tip slope of
    that section's modes. Setting the forward pitch rate to it zeroes the joint's rate
    exactly (:func:`joint_rate` subtracts this very sum)."""
    seat = y[base + 2 + kj]
    if kj >= 1:
        eta = base + 2 + p.n_modes.size
        for j in range(kj):
            eta += p.n_modes[j]
        for i in range(p.n_modes[kj]):
            seat += p.side[kj] * p.tip_slope[kj, i] * y[eta + i]
    return seat


@njit(cache=True, inline="always")
def joint_direction_into(p, kj, u):
    """``c_k`` (:func:`slenderflight.assembly.joint_direction`) written into ``u`` (zeros
    of the coordinates' length)."""
    u[2 + kj] = -1.0
    u[3 + kj] = 1.0
    if kj >= 1:
        eta = 2 + p.n_modes.size
        for j in range(kj):
            eta += p.n_modes[j]
        for i in range(p.n_modes[kj]):
            u[eta + i] = -p.side[kj] * p.tip_slope[kj, i]
    return u
