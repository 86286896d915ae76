"""The strategy tick compiled with numba: the same arithmetic as ``SharedControl.step_reference``
(the readable numpy version, which stays the specification), on flat arrays, with no Python
objects inside. ``tests/test_kernel.py`` checks that both give the same commands and telemetry
on recorded and synthetic observations for the four strategies.

Modes are integers: 0 individual, 1 coordinated, 2 released, 3 fetching.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

MODE_CODES = {"individual": 0, "coordinated": 1, "released": 2, "fetching": 3}
MODE_NAMES = ("individual", "coordinated", "released", "fetching")

# indices into the scalar-constant vector
(D1, D2, K_OMEGA, CLIP, MIN_H, SPEED_IND, SPEED_COORD, EPS_F, FT_U, FT_C, MOD_A, MOD_B,
 MIN_SEP, REL_MARGIN, FETCH_TOL, FETCH_LIM, ROLL_DZ, YAW_DZ, OMEGA_LIM, SQUEEZE_LIM,
 BASIS_MIN, FORCE_ON, COORD_ON, J, LATCH, N_CONST) = range(26)
# rows of the vector-constant array
K_O, D_O, A_IND, A_C, A_D, P_DIAG, X_O = range(7)


@njit(cache=True)
def _deadzone(x, w):
    if x > w:
        return x - w
    if x < -w:
        return x + w
    return 0.0


@njit(cache=True)
def _smooth_step(x, a, b):
    if x < a:
        return 0.0
    if x > b:
        return 1.0
    return 0.5 * (1.0 - math.cos(math.pi * (x - a) / (b - a)))


@njit(cache=True)
def _palm_normal(q, out):
    w, x, y, z = q[0], q[1], q[2], q[3]
    out[0] = 2 * (x * z + w * y)
    out[1] = 2 * (y * z - w * x)
    out[2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def _qmul(p0, p1, p2, p3, q0, q1, q2, q3):
    return (p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
            p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
            p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1,
            p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0)


@njit(cache=True)
def _arm_output(i, v_in, x, v, q, w, zod, wh, e, cst, vec, dt, speed_lim,
                out_vd, out_wd, out_f, out_t):
    """Saturation, minimum height, eq. 3 with the state-varying damping, eq. 4 (Appendix B)."""
    vx, vy, vz = v_in[0], v_in[1], v_in[2]
    n = math.sqrt(vx * vx + vy * vy + vz * vz)
    if n > speed_lim and n > 0.0:
        s = speed_lim / n
        vx, vy, vz = vx * s, vy * s, vz * s
    floor = min((cst[MIN_H] - x[i, 2]) / dt, 0.0)
    if vz < floor:
        vz = floor
    out_vd[i, 0], out_vd[i, 1], out_vd[i, 2] = vx, vy, vz
    n = math.sqrt(vx * vx + vy * vy + vz * vz)
    if n > cst[BASIS_MIN]:
        e[i, 0], e[i, 1], e[i, 2] = vx / n, vy / n, vz / n
    d1, d2 = cst[D1], cst[D2]
    ex, ey, ez = vx - v[i, 0], vy - v[i, 1], vz - v[i, 2]
    proj = (d1 - d2) * (e[i, 0] * ex + e[i, 1] * ey + e[i, 2] * ez)
    out_f[i, 0] = d2 * ex + proj * e[i, 0]
    out_f[i, 1] = d2 * ey + proj * e[i, 1]
    out_f[i, 2] = d2 * ez + proj * e[i, 2]
    # orientation: alignment error zeta (Rodrigues read as atan2(s, c) k/s)
    qw, qx, qy, qz = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
    zx = 2 * (qx * qz + qw * qy)
    zy = 2 * (qy * qz - qw * qx)
    zz = 1 - 2 * (qx * qx + qy * qy)
    dx, dy, dz = zod[i, 0], zod[i, 1], zod[i, 2]
    kx = zy * dz - zz * dy
    ky = zz * dx - zx * dz
    kz = zx * dy - zy * dx
    s = math.sqrt(kx * kx + ky * ky + kz * kz)
    c = zx * dx + zy * dy + zz * dz
    if s < 1e-9:
        if c > 0.0:
            zex, zey, zez = 0.0, 0.0, 0.0
        else:
            if abs(zx) < 0.9:
                rx, ry, rz = 1.0, 0.0, 0.0
            else:
                rx, ry, rz = 0.0, 1.0, 0.0
            dd = rx * zx + ry * zy + rz * zz
            ax, ay, az = rx - dd * zx, ry - dd * zy, rz - dd * zz
            na = math.sqrt(ax * ax + ay * ay + az * az)
            zex, zey, zez = math.pi * ax / na, math.pi * ay / na, math.pi * az / na
    else:
        f = math.atan2(s, c) / s
        zex, zey, zez = f * kx, f * ky, f * kz
    # omega_d,zeta: quaternion of the clipped error, Q_d = Qe * Q, k (Q^-1 * (Q_d - Q))
    cx, cy, cz = zex, zey, zez
    nz = math.sqrt(cx * cx + cy * cy + cz * cz)
    if nz > cst[CLIP] and nz > 0.0:
        sc = cst[CLIP] / nz
        cx, cy, cz = cx * sc, cy * sc, cz * sc
    th = math.sqrt(cx * cx + cy * cy + cz * cz)
    if th < 1e-12:
        e0, e1, e2, e3 = 1.0, 0.5 * cx, 0.5 * cy, 0.5 * cz
    else:
        sh = math.sin(0.5 * th) / th
        e0, e1, e2, e3 = math.cos(0.5 * th), sh * cx, sh * cy, sh * cz
    d0, d1q, d2q, d3q = _qmul(e0, e1, e2, e3, qw, qx, qy, qz)
    _, wx_e, wy_e, wz_e = _qmul(qw, -qx, -qy, -qz, d0 - qw, d1q - qx, d2q - qy, d3q - qz)
    k = cst[K_OMEGA]
    wx_e, wy_e, wz_e = k * wx_e, k * wy_e, k * wz_e
    tx = 2.0 * (qy * wz_e - qz * wy_e)
    ty = 2.0 * (qz * wx_e - qx * wz_e)
    tz = 2.0 * (qx * wy_e - qy * wx_e)
    wdx = wx_e + qw * tx + (qy * tz - qz * ty) + wh[i, 0]
    wdy = wy_e + qw * ty + (qz * tx - qx * tz) + wh[i, 1]
    wdz = wz_e + qw * tz + (qx * ty - qy * tx) + wh[i, 2]
    out_wd[i, 0], out_wd[i, 1], out_wd[i, 2] = wdx, wdy, wdz
    out_t[i, 0] = vec[K_O, 0] * zex + vec[D_O, 0] * (wdx - w[i, 0])
    out_t[i, 1] = vec[K_O, 1] * zey + vec[D_O, 1] * (wdy - w[i, 1])
    out_t[i, 2] = vec[K_O, 2] * zez + vec[D_O, 2] * (wdz - w[i, 2])


@njit(cache=True)
def _foot(xi, cst, vec, Yp_u, out_xd):
    """Eq. 8 for one foot: attractor (min height applied) and omega_h (returned)."""
    s3 = _deadzone(xi[3], cst[ROLL_DZ])
    s4 = _deadzone(xi[4], cst[YAW_DZ])
    for r in range(3):
        acc = Yp_u[r, 0] * xi[0] + Yp_u[r, 1] * xi[1] + Yp_u[r, 2] * xi[2] + \
            Yp_u[r, 3] * s3 + Yp_u[r, 4] * s4
        out_xd[r] = acc + vec[X_O, r]
    if out_xd[2] < cst[MIN_H]:
        out_xd[2] = cst[MIN_H]
    om = Yp_u[3, 0] * xi[0] + Yp_u[3, 1] * xi[1] + Yp_u[3, 2] * xi[2] + Yp_u[3, 3] * s3 + \
        Yp_u[3, 4] * s4
    return min(max(om, -cst[OMEGA_LIM]), cst[OMEGA_LIM])


@njit(cache=True)
def _center(xi_j, x0d, cst, vec, Yp_c, out_c):
    """Eq. 21 without the latched offset: x_d^C, returns (xdot_h, omega_h)."""
    s3 = _deadzone(xi_j[3], cst[ROLL_DZ])
    s4 = _deadzone(xi_j[4], cst[YAW_DZ])
    o = np.empty(5)
    for r in range(5):
        o[r] = Yp_c[r, 0] * xi_j[0] + Yp_c[r, 1] * xi_j[1] + Yp_c[r, 2] * xi_j[2] + \
            Yp_c[r, 3] * s3 + Yp_c[r, 4] * s4
    sign = -0.5 if cst[J] == 1.0 else 0.5
    for r in range(3):
        out_c[r] = o[r] + vec[X_O, r] + sign * x0d[r]
    xh = min(max(o[3], -cst[SQUEEZE_LIM]), cst[SQUEEZE_LIM])
    om = min(max(o[4], -cst[OMEGA_LIM]), cst[OMEGA_LIM])
    return xh, om


@njit(cache=True)
def tick(cst, vec, zod_fixed, k_m, d_m, haptic, effort, Yp_u, Yp_c, YF_u, YF_c, Om,
         mode, win, count, index, e, x0d, off, fetched, once,
         x, v, q, w, F, xi, xid, dt,
         out_vd, out_wd, out_f, out_t, out_taud, out_taum, out_fn, out_fd, out_mu, out_attr,
         out_zod, out_whtel, out_misc):
    """One control tick. ``win``, ``e``, ``x0d``, ``off``, ``fetched`` are updated in place.
    Returns (mode, count, index, once, grasped); mode -1 means a non-finite input or a non-unit
    quaternion (nothing was updated: the caller holds)."""
    acc = dt
    for i in range(2):
        for r in range(3):
            acc += x[i, r] + v[i, r] + w[i, r] + F[i, r]
        for r in range(4):
            acc += q[i, r]
        for r in range(5):
            acc += xi[i, r] + xid[i, r]
        n2 = q[i, 0] ** 2 + q[i, 1] ** 2 + q[i, 2] ** 2 + q[i, 3] ** 2
        if abs(n2 - 1.0) > 2e-3:
            return -1, count, index, once, False
    if not math.isfinite(acc):
        return -1, count, index, once, False
    nwin = win.shape[1]
    zo = np.empty((2, 3))
    for i in range(2):
        _palm_normal(q[i], zo[i])
        out_fn[i] = -(F[i, 0] * zo[i, 0] + F[i, 1] * zo[i, 1] + F[i, 2] * zo[i, 2])
        win[i, index] = out_fn[i]
    count = min(count + 1, nwin)
    index = (index + 1) % nwin
    for i in range(2):
        if count >= nwin:
            acc = 0.0
            for k in range(nwin):
                acc += win[i, k]
            out_mu[i] = acc / nwin
        else:
            out_mu[i] = 0.0
    grasped = out_mu[0] >= cst[EPS_F] and out_mu[1] >= cst[EPS_F]
    xd = np.empty((2, 3))
    omh = np.empty(2)
    for i in range(2):
        omh[i] = _foot(xi[i], cst, vec, Yp_u, xd[i])
    xD = np.empty(3)
    for r in range(3):
        xD[r] = x[1, r] - x[0, r]
    dist = math.sqrt(xD[0] ** 2 + xD[1] ** 2 + xD[2] ** 2)
    j = int(cst[J])
    if cst[COORD_ON] == 1.0:
        latch = False
        if mode == 0 and grasped:
            mode, latch = 1, True
        elif mode == 1 and not grasped:
            mode = 2
        elif mode == 2:
            if grasped:
                mode, latch = 1, True
            elif dist > math.sqrt(x0d[0] ** 2 + x0d[1] ** 2 + x0d[2] ** 2) + cst[REL_MARGIN]:
                mode = 3
                fetched[0], fetched[1] = 0.0, 0.0
        if mode == 3:
            for i in range(2):
                ddx = xd[i, 0] - x[i, 0]
                ddy = xd[i, 1] - x[i, 1]
                ddz = xd[i, 2] - x[i, 2]
                if fetched[i] == 1.0 or math.sqrt(ddx * ddx + ddy * ddy + ddz * ddz) < \
                        cst[FETCH_TOL]:
                    fetched[i] = 1.0
            if fetched[0] == 1.0 and fetched[1] == 1.0:
                mode = 0
                fetched[0], fetched[1] = 0.0, 0.0
        if latch:
            once = True
            for r in range(3):
                x0d[r] = vec[P_DIAG, r] * xD[r]
            if cst[LATCH] == 1.0:
                c = np.empty(3)
                _center(xi[j], x0d, cst, vec, Yp_c, c)
                for r in range(3):
                    off[r] = 0.5 * (x[0, r] + x[1, r]) - c[r]
            else:
                for r in range(3):
                    off[r] = 0.0
    vd = np.zeros((2, 3))
    wh = np.zeros((2, 3))
    for i in range(2):
        out_fd[i] = 0.0
        for r in range(5):
            out_taud[i, r] = 0.0
    xdot_h = 0.0
    if mode == 1 or mode == 2:
        speed = cst[SPEED_COORD]
        c = np.empty(3)
        xdot_h, om = _center(xi[j], x0d, cst, vec, Yp_c, c)
        for r in range(3):
            c[r] += off[r]
        if c[2] < cst[MIN_H]:
            c[2] = cst[MIN_H]
        g = grasped and mode == 1
        xdd = np.empty(3)
        for r in range(3):
            xdd[r] = x0d[r] if g else vec[P_DIAG, r] * xD[r]
        nd = math.sqrt(xdd[0] ** 2 + xdd[1] ** 2 + xdd[2] ** 2)
        nl = np.empty(3)
        for r in range(3):
            nl[r] = xdd[r] / nd if nd > 1e-9 else zod_fixed[0, r]
        sep = abs(xD[0] * nl[0] + xD[1] * nl[1] + xD[2] * nl[2]) > cst[MIN_SEP]
        vc = np.empty(3)
        vdd = np.empty(3)
        for r in range(3):
            vc[r] = vec[A_C, r] * (c[r] - 0.5 * (x[0, r] + x[1, r]))
            vdd[r] = vec[A_D, r] * (xdd[r] - xD[r])
        if xdot_h > 0.0 and not sep:
            xdot_h = 0.0
        if cst[FORCE_ON] == 1.0 and g and sep:
            ft = cst[FT_C]
            dotl = vc[0] * nl[0] + vc[1] * nl[1] + vc[2] * nl[2]
            alpha_r = _smooth_step(-cst[D1] * dotl + ft, cst[MOD_A], cst[MOD_B])
            alpha_l = _smooth_step(cst[D1] * dotl + ft, cst[MOD_A], cst[MOD_B])
            out_fd[0] = ft * (2.0 - alpha_r)
            out_fd[1] = ft * (2.0 - alpha_l)
        for r in range(3):
            vd[0, r] = vc[r] - 0.5 * vdd[r] + (out_fd[0] / cst[D1] + xdot_h) * nl[r]
            vd[1, r] = vc[r] + 0.5 * vdd[r] - (out_fd[1] / cst[D1] + xdot_h) * nl[r]
            out_zod[0, r] = nl[r]
            out_zod[1, r] = -nl[r]
        sj = 1.0 if j == 0 else -1.0
        for r in range(3):
            wh[0, r] = om * sj * nl[r]
            wh[1, r] = om * sj * nl[r]
        for k in range(5):
            acc = 0.0
            for r in range(3):
                acc += YF_c[k, r] * (F[j, r] + out_fd[j] * out_zod[j, r])
            out_taud[j, k] = acc
        for r in range(3):
            out_attr[0, r] = c[r] - 0.5 * xdd[r]
            out_attr[1, r] = c[r] + 0.5 * xdd[r]
        for i in range(2):
            out_whtel[i] = wh[i, 0] * out_zod[i, 0] + wh[i, 1] * out_zod[i, 1] + \
                wh[i, 2] * out_zod[i, 2]
    elif mode == 3:
        speed = cst[SPEED_IND]
        for i in range(2):
            for r in range(3):
                out_zod[i, r] = zod_fixed[i, r]
                out_attr[i, r] = xd[i, r]
            out_whtel[i] = omh[i]
            if fetched[i] == 1.0:
                for r in range(3):
                    vd[i, r] = vec[A_IND, r] * (xd[i, r] - x[i, r])
                    wh[i, r] = omh[i] * zo[i, r]
                for k in range(5):
                    out_taud[i, k] = YF_u[k, 0] * F[i, 0] + YF_u[k, 1] * F[i, 1] + \
                        YF_u[k, 2] * F[i, 2]
            else:
                for k in range(5):
                    cue = Om[k, 0] * (x[i, 0] - xd[i, 0]) + Om[k, 1] * (x[i, 1] - xd[i, 1]) + \
                        Om[k, 2] * (x[i, 2] - xd[i, 2])
                    out_taud[i, k] = min(max(cue, -cst[FETCH_LIM]), cst[FETCH_LIM])
    else:
        speed = cst[SPEED_IND]
        use_force = cst[FORCE_ON] == 1.0 and cst[COORD_ON] == 0.0 and grasped and \
            abs(xD[0] * zod_fixed[1, 0] + xD[1] * zod_fixed[1, 1] + xD[2] * zod_fixed[1, 2]) > \
            cst[MIN_SEP]
        for i in range(2):
            for r in range(3):
                vd[i, r] = vec[A_IND, r] * (xd[i, r] - x[i, r])
            if use_force:
                out_fd[i] = cst[FT_U]
                for r in range(3):
                    vd[i, r] = vd[i, r] + (cst[FT_U] / cst[D1]) * zo[i, r]
            for r in range(3):
                wh[i, r] = omh[i] * zo[i, r]
                out_zod[i, r] = zod_fixed[i, r]
                out_attr[i, r] = xd[i, r]
            for k in range(5):
                acc = 0.0
                for r in range(3):
                    acc += YF_u[k, r] * (F[i, r] + out_fd[i] * zo[i, r])
                out_taud[i, k] = acc
            out_whtel[i] = omh[i]
    for i in range(2):
        _arm_output(i, vd[i], x, v, q, w, out_zod, wh, e, cst, vec, dt, speed,
                    out_vd, out_wd, out_f, out_t)
        for k in range(5):
            t = min(max(out_taud[i, k], -haptic[k]), haptic[k])
            out_taud[i, k] = t
            m = t - k_m[k] * xi[i, k] - d_m[k] * xid[i, k]
            out_taum[i, k] = min(max(m, -effort[k]), effort[k])
    out_misc[0] = xdot_h
    out_misc[1] = dist
    out_misc[2] = math.sqrt(x0d[0] ** 2 + x0d[1] ** 2 + x0d[2] ** 2) + cst[REL_MARGIN]
    return mode, count, index, once, grasped
