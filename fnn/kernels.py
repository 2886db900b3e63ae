"""The fuzzy-neural controller's numba kernels: the networks (``_anfis_group_kernel``), the
conditional integration (``_integrate_kernel``), the Table 7-1 adaptation (``update_kernel``,
``_mu``) and the whole controller step in one call (``_fused_step``).

Their Python callers (``fnn.hierarchy``, ``fnn.adaptation``) reach them through
``fnn.native``: ``_fused_step`` ahead of time where ``make`` built ``fnn._native`` from these
sources, numba's JIT otherwise; the rest always through the JIT (training and the reference
paths).  A process that flies with the built module never imports this one, nor numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from core import compile_notice
from core.rotations import attitude_error_nb, thrust_attitude_nb
from fnn.kernel_layout import ST_ATTITUDE, ST_DESATURATE, ST_VOLTS

compile_notice.kernels_imported()  # a first run's compile says so (core/compile_notice.py)


@njit(cache=True)
def _mu(x, t, j):  # pragma: no cover - compiled
    """Term ``j`` of a packed term set ``t`` (rows: centre, -1/(2 s^2), slope, is-Gaussian)."""
    d = x - t[0, j]
    if t[3, j] > 0.5:
        return math.exp(d * d * t[1, j])
    return min(max(1.0 + t[2, j] * d, 0.0), 1.0)


@njit(cache=True)
def update_kernel(dt, e, e_dot, k, te, td, singletons, mask, weights,
                   last_adjustment):  # pragma: no cover - compiled
    """Compiled ``FuzzyAdaptation.update``: ``FuzzyAdjuster.sugeno`` (product t-norm, rule
    r = j * 7 + i for e_dot term j, e term i) and the update law, loop by loop.  ``k``: error
    gain, e universe lo/hi, e_dot universe lo/hi, rest adjustment, gamma, leak, w_min, w_max."""
    gain, lo_e, hi_e, lo_d, hi_d, a0, gamma, leak, w_min, w_max = (
        k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8], k[9])
    n_t = te.shape[1]
    mu_e = np.empty(n_t)
    mu_d = np.empty(n_t)
    for n in range(e.shape[0]):
        x = min(max(min(max(gain * e[n], -1.0), 1.0), lo_e), hi_e)
        y = min(max(min(max(gain * e_dot[n], -3.0), 3.0), lo_d), hi_d)
        for j in range(n_t):
            mu_e[j] = _mu(x, te, j)
            mu_d[j] = _mu(y, td, j)
        num = 0.0
        den = 0.0
        for j in range(n_t):
            for i in range(n_t):
                w = mu_d[j] * mu_e[i]
                num += w * singletons[j * n_t + i]
                den += w
        a = max(num / den - a0, 0.0) / (1.0 - a0)
        last_adjustment[n] = a
        w_n = weights[n]
        if mask[n]:
            w_n = w_n + dt * (gamma * a * (w_max - w_n) - leak * (w_n - 1.0))
        weights[n] = min(max(w_n, w_min), w_max)


@njit(cache=True, fastmath=False)
def _anfis_group_kernel(x, inv_scale, centres, neg_inv_2s2, rule_index, consequents, mid,
                        half, out):  # pragma: no cover - compiled
    """Compiled ``AnfisGroup.__call__``: the same arithmetic, scalar loops (no temporaries)."""
    k_n, n_in, m_n = centres.shape
    r_n = rule_index.shape[0]
    z = np.empty(n_in)
    log_mu = np.empty((n_in, m_n))
    log_w = np.empty(r_n)
    for k in range(k_n):
        for i in range(n_in):
            z[i] = x[k, i] * inv_scale[k, i]
            for j in range(m_n):
                d = z[i] - centres[k, i, j]
                log_mu[i, j] = d * d * neg_inv_2s2[k, i, j]
        top = -np.inf
        for r in range(r_n):
            s = 0.0
            for i in range(n_in):
                s += log_mu[i, rule_index[r, i]]
            log_w[r] = s
            if s > top:
                top = s
        num = 0.0
        den = 0.0
        for r in range(r_n):
            w = math.exp(log_w[r] - top)
            lin = consequents[k, r, n_in]
            for i in range(n_in):
                lin += consequents[k, r, i] * z[i]
            num += w * lin
            den += w
        out[k] = mid[k] + half[k] * math.tanh(num / den)


@njit(cache=True)
def _integrate_kernel(integral, weights, saturated, i_err_max, i_max, err, gate, dt,
                      start):  # pragma: no cover - compiled
    """``FnnHierarchy._integrate`` for loops ``start .. start + len(err)`` (in place)."""
    for n in range(err.shape[0]):
        k = start + n
        lim = i_err_max[k]
        e = min(max(err[n], -lim), lim)
        taper = min(max(2.0 - abs(err[n]) / lim, 0.0), 1.0)
        if saturated[k] and e * integral[k] > 0:
            continue
        v = integral[k] + weights[k] * (taper * gate[n]) * e * dt
        integral[k] = min(max(v, -i_max[k]), i_max[k])


@njit(cache=True)
def _fused_step(dt, s, c, st, integral, weights, saturated, i_err_max, i_max,
                gp, gt, gr, ad_on, ad_k, ad_te, ad_td, ad_single, ad_mask, ad_w, ad_last,
                e_scale, e_dot_scale, vss_hat, li, lo, out):  # pragma: no cover - compiled
    """``FnnHierarchy.update`` (networks, seed's static thrust law, ``measured_speed=False``)
    in one compiled call: the same formulas in the same order as the Python path, which stays
    the reference (``tests/test_fnn_flight.py`` checks them equal).  ``c``: max speed, max
    position error, accel gate, gate tau, drag k, rate-derivative filter, mass, gravity, min /
    max thrust, tan tilt, inertia 3, 2 l, yaw gain, F_max, thrust per volt^2, V_max, lead
    (quad, speed constant, gain, tau_c), lead enabled, attitude mode.  ``st``: has last vz
    error, last vz error, its filtered rate, the gate's memory 3."""
    rx, ry, rz = s[6], s[7], s[8]
    n = math.hypot(rx, ry)
    if n > c[0]:
        rx, ry = rx * (c[0] / n), ry * (c[0] / n)
    if s[9] > 0.5:
        ex, ey, ez = s[10] - s[0], s[11] - s[1], s[12] - s[2]
    else:
        ex = ey = ez = 0.0
    lim = c[1]
    n = math.hypot(ex, ey)
    if n > lim:
        ex, ey = ex * (lim / n), ey * (lim / n)
    ez = min(max(ez, -lim), lim)
    evx, evy, evz = rx - s[3], ry - s[4], rz - s[5]
    if s[13] > 0.5:
        ax_ref, ay_ref, az_ref = s[14], s[15], s[16]
    else:
        ax_ref = ay_ref = az_ref = 0.0
    gate = np.ones(3)
    if c[2] > 0:
        decay = math.exp(-dt / c[3]) if c[3] > 0 else 0.0
        st[3] = max(abs(ax_ref), st[3] * decay)
        st[4] = max(abs(ay_ref), st[4] * decay)
        st[5] = max(abs(az_ref), st[5] * decay)
        g = c[2]
        gate[0] = max(1.0 - st[3] / g, 0.0)
        gate[1] = max(1.0 - st[4] / g, 0.0)
        gate[2] = max(1.0 - st[5] / g, 0.0)
    err = np.empty(3)
    err[0], err[1], err[2] = ex, ey, ez
    _integrate_kernel(integral, weights, saturated, i_err_max, i_max, err, gate, dt, 0)
    x_pos = np.empty((3, 3))
    x_pos[0, 0], x_pos[0, 1], x_pos[0, 2] = ex, evx, integral[0]
    x_pos[1, 0], x_pos[1, 1], x_pos[1, 2] = ey, evy, integral[1]
    x_pos[2, 0], x_pos[2, 1], x_pos[2, 2] = ez, evz, integral[2]
    u_pos = np.empty(3)
    _anfis_group_kernel(x_pos, gp[0], gp[1], gp[2], gp[3], gp[4], gp[5], gp[6], u_pos)
    un, ue, ud = u_pos[0], u_pos[1], u_pos[2]
    dk = c[4]
    acc_x = un + dk * abs(rx) * rx + ax_ref
    acc_y = ue + dk * abs(ry) * ry + ay_ref
    vz_err = rz + ud - s[5]
    if st[0] > 0.5 and dt > 0:
        raw = (vz_err - st[1]) / dt
        k = c[5]
        a = dt / (k + dt) if k > 0 else 1.0
        st[2] += a * (raw - st[2])
    st[0], st[1] = 1.0, vz_err
    e1 = np.empty(1)
    e1[0] = -vz_err
    _integrate_kernel(integral, weights, saturated, i_err_max, i_max, e1, np.ones(1), dt, 3)
    x_thr = np.empty((1, 3))
    x_thr[0, 0], x_thr[0, 1], x_thr[0, 2] = -vz_err, -st[2], integral[3]
    u1 = np.empty(1)
    _anfis_group_kernel(x_thr, gt[0], gt[1], gt[2], gt[3], gt[4], gt[5], gt[6], u1)
    u_up = u1[0]
    acc_z = -u_up + az_ref
    m = c[6]
    f_up = m * (c[7] - acc_z)
    f_up_c = min(max(f_up, c[8]), c[9])
    fx, fy = m * acc_x, m * acc_y
    h_lim = f_up_c * c[10]
    n = math.hypot(fx, fy)
    sat_h = n > h_lim
    if sat_h:
        fx, fy = fx * (h_lim / n), fy * (h_lim / n)
    saturated[0] = sat_h
    saturated[1] = sat_h
    saturated[3] = f_up_c != f_up
    q = (s[18], s[19], s[20], s[21])
    qd = thrust_attitude_nb(fx, fy, -f_up_c, s[17])
    r22 = 1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2)
    thrust_n = min(f_up_c / max(r22, 0.5), c[9])
    li[:3] = x_pos
    li[3] = x_thr[0]
    out[5] = thrust_n
    attitude = c[24] > 0.5
    if attitude:
        out[4] = ST_ATTITUDE
        out[6], out[7], out[8], out[9] = qd[0], qd[1], qd[2], qd[3]
    else:
        ea = attitude_error_nb(q, qd)
        w0, w1, w2 = s[22], s[23], s[24]
        err[0], err[1], err[2] = ea[0], ea[1], ea[2]
        gate[:] = 1.0
        _integrate_kernel(integral, weights, saturated, i_err_max, i_max, err, gate, dt, 4)
        x_rot = np.empty((3, 3))
        x_rot[0, 0], x_rot[0, 1], x_rot[0, 2] = ea[0], -w0, integral[4]
        x_rot[1, 0], x_rot[1, 1], x_rot[1, 2] = ea[1], -w1, integral[5]
        x_rot[2, 0], x_rot[2, 1], x_rot[2, 2] = ea[2], -w2, integral[6]
        alpha = np.empty(3)
        _anfis_group_kernel(x_rot, gr[0], gr[1], gr[2], gr[3], gr[4], gr[5], gr[6], alpha)
        li[4:] = x_rot
        lo[:3] = u_pos
        lo[3] = u_up
        lo[4:] = alpha
        # FnnHierarchy._motors, its common case
        a0, a1, a2 = alpha[0], alpha[1], alpha[2]
        ix, iy, iz = c[11], c[12], c[13]
        tx = ix * a0 + (iz - iy) * w1 * w2
        ty = iy * a1 + (ix - iz) * w2 * w0
        tz = iz * a2 + (iy - ix) * w0 * w1
        two_l, yaw_gain = c[14], c[15]
        r, pc, y, b = tx / two_l, ty / two_l, tz / yaw_gain, thrust_n / 4.0
        f = np.empty(4)
        f[0], f[1], f[2], f[3] = b + pc + y, b + r - y, b - pc + y, b - r - y
        fmax = c[16]
        if f.min() >= 0.0 and f.max() <= fmax:
            saturated[4] = saturated[5] = saturated[6] = False
            out[4] = ST_VOLTS
            kv, vmax = c[17], c[18]
            qa, kb, gain, tau_c = c[19], c[20], c[21], c[22]
            for i in range(4):
                vss = min(math.sqrt(min(max(f[i], 0.0), fmax) / kv), vmax)
                if c[23] < 0.5:
                    out[i] = min(max(vss, 0.0), vmax)
                    continue
                v0 = vss_hat[i]
                omega = (-kb + math.sqrt(kb * kb + 4.0 * qa * max(v0, 0.0))) / (2.0 * qa)
                tau_m = 1.0 / (gain * (kb + 2.0 * qa * max(omega, 0.0)))
                u = min(max(v0 + (tau_m / tau_c) * (vss - v0), 0.0), vmax)
                out[i] = u
                vss_hat[i] = u + (v0 - u) * math.exp(-max(dt, 0.0) / tau_m)
        else:
            out[4] = ST_DESATURATE
    if ad_on:
        na = 3 if attitude else 7
        e = np.empty(na)
        e_dot = np.empty(na)
        for i in range(na):
            e[i] = li[i, 0] / e_scale[i]
            e_dot[i] = li[i, 1] / e_dot_scale[i]
        adj = np.empty(na)
        w = ad_w[:na].copy()
        update_kernel(dt, e, e_dot, ad_k, ad_te, ad_td, ad_single, ad_mask, w, adj)
        ad_w[:na] = w
        ad_last[:na] = adj
        weights[:na] = ad_w[:na]
