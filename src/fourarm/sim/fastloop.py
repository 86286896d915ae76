"""The closed loop compiled: ports, strategy tick, legs, log row and physics in one numba call.

``ClosedLoop.tick`` (``fourarm.sim.loop``) is the readable specification of one control tick:
read both arms and both platforms through their ports, step the strategy, write the joint and
platform torques, apply the operator's feet and hands, log a row, advance the physics. This
module computes the same tick on flat arrays, calling MuJoCo's C library directly
(``mj_step``, ``mj_jacSite``, ``mju_mat2Quat``) so that no Python runs between physics steps.
``tests/test_fastloop.py`` checks that both paths give the same trial log.

A call of :func:`run_ticks` finishes ``n`` ticks whose first half (ports and strategy) is
already done, and does the first half of the next one, so that the operator's planning layer
(Python, between calls) sees the percept of its tick exactly as in the reference loop.
The virtual participant's legs (impedance, noise, fatigue) run inside, every tick
(:func:`legs_tick`, tested equal to ``VirtualParticipant._legs``).
"""

from __future__ import annotations

import glob
import math
import os
import weakref

import mujoco
import numpy as np
from numba import njit, types

from fourarm.operator import fastplan as _fp
from fourarm.operator.fastplan import (
    N_P,
    P_MODE,
    P_OBJ,
    P_PALMS,
    P_QUAT,
    P_SCALE,
    P_T,
    P_TAU,
    P_XI,
    P_XID,
)
from fourarm.sim.loop import Percept
from fourarm.sim.twin import SCALE_DISPLAY_TAU_S
from fourarm.strategies import kernel as _k

GRAVITY_M_S2 = 9.81


def _load_mujoco_library() -> bool:
    """Make libmujoco's symbols visible to numba's linker; False where it cannot be found."""
    import llvmlite.binding as llvm

    here = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco*.dll"):
        found = sorted(glob.glob(os.path.join(here, pattern)))
        if found:
            llvm.load_library_permanently(found[0])
            return True
    return False


AVAILABLE = _load_mujoco_library()

# MuJoCo's C API; pointers are passed as integers (same register class on x86-64 and arm64).
_mj_step = types.ExternalFunction("mj_step", types.void(types.intp, types.intp))
_mju_mat2quat = types.ExternalFunction("mju_mat2Quat", types.void(types.intp, types.intp))

# integer state (``ist``)
(I_MODE, I_COUNT, I_INDEX, I_ONCE, I_GRASPED, I_VALID, I_AGE_L, I_AGE_R, I_LOG_N,
 I_STEPS_LEFT, N_IST) = range(11)
# float state (``fst``)
F_SCALE, F_T0, F_DT, F_SCALE_A, F_D2, F_TIME, F_PHYS_DT, N_FST = range(8)
# per-arm indices (``arm_i`` rows): qadr 0-6, dadr 7-13, actuators 14-20, then these
A_PALM, A_FT, A_FORCE, A_JNT, N_ARM_I = 21, 22, 23, 24, 31  # joint ids 24-30
# per-arm floats (``arm_f`` rows): bias 0-2, torque limit 3-9, q_rest 10-16, then these
A_MASS, A_ALPHA, A_KNS, A_DNS, A_NOISE, N_ARM_F = 17, 18, 19, 20, 21, 22
# per-platform indices (``plat_i`` rows): qadr 0-4, dadr 5-9, motor 10-14, foot 15-19
# global indices (``gi``)
G_OBJECT, G_SCALE, G_SUBSTEPS, G_NV, G_HANDS, G_LAZY_SENSORS, N_GI = range(7)
SENSOR_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
# leg scalars (``lscal``), see VirtualParticipant.legs_constants
L_GAIN, L_YAW, L_NOISE_K, L_DT, L_LD, L_LR, L_REST = range(7)
# leg vectors (``lvec`` rows)
LV_K0, LV_KCAP, LV_DTIME, LV_MVC, LV_FLOOR = range(5)


def disable_flags_view(model) -> np.ndarray | None:
    """A one-element int32 view of ``model.opt.disableflags`` inside the mjModel struct, found
    by writing two probe values through the Python binding and looking for the one int that
    follows them; None where it is not found exactly once (then sensors stay on)."""
    import ctypes
    import sys

    span = 16384
    old = int(model.opt.disableflags)
    probes = []
    try:
        for value in (0x2A5A5, 0x11234):
            model.opt.disableflags = value
            probes.append(np.frombuffer(ctypes.string_at(model._address, span), dtype=np.int32))
    finally:
        model.opt.disableflags = old
    if sys.byteorder != "little":
        return None
    hits = np.flatnonzero((probes[0] == 0x2A5A5) & (probes[1] == 0x11234))
    if len(hits) != 1:
        return None
    cell = (ctypes.c_int32 * 1).from_address(model._address + 4 * int(hits[0]))
    view = np.frombuffer(cell, dtype=np.int32)
    return view if int(view[0]) == old else None


@njit(cache=True)
def _physics(mp, dp, substeps, lazy_sensors, opt_flags):
    """``substeps`` mj_step calls. With ``lazy_sensors`` the sensors (the F/T sensors' extra
    post-constraint pass, the scale) are computed only on the last one, the only one whose
    readings the control tick uses; sensors never act on the dynamics, so the trajectory is
    the same (tested)."""
    base = opt_flags[0]
    for s in range(substeps):
        if lazy_sensors:
            opt_flags[0] = base if s == substeps - 1 else base | SENSOR_OFF
        _mj_step(mp, dp)
    opt_flags[0] = base


@njit(cache=True)
def legs_tick(xi, xid, xi_eq, lscal, lvec, act, m_a, m_f, m_r, f_rate, r_rate, noise, out,
              acc):
    """``VirtualParticipant._legs`` compiled: foot forces ``out`` (2, 5); ``act``, the fatigue
    compartments and ``acc`` = [integrated activation, peak fatigue] updated in place."""
    yaw = lscal[L_YAW]
    lim10 = math.radians(10.0)
    for i in range(2):
        internal = yaw
        external = 2.0 * yaw
        if i == 1:
            lo, hi = -external, internal
        else:
            lo, hi = -internal, external
        for r in range(5):
            eq = xi_eq[i, r]
            if r == 4:
                eq = min(max(eq, lo - lim10), hi + lim10)
            k = lvec[LV_K0, r] * (1.0 + lscal[L_GAIN] * act[i, r])
            k = min(k, lvec[LV_KCAP, r])
            d = lvec[LV_DTIME, r] * k
            if r >= 2:
                d = min(d, 0.8)
            out[i, r] = k * (eq - xi[i, r]) - d * xid[i, r]
        x4 = xi[i, 4]
        over = abs(x4) - (internal if (x4 > 0) == (i == 1) else external)
        if over > 0:
            out[i, 4] -= math.copysign(0.5 * (math.exp(over / math.radians(3.0)) - 1.0), x4)
        for r in range(5):
            cap = lvec[LV_MVC, r] * (m_a[i, r] + m_r[i, r])
            tau = min(max(out[i, r], -cap), cap)
            tau = tau * (1.0 + lscal[L_NOISE_K] * noise[i, 0, r]) + \
                lvec[LV_FLOOR, r] * noise[i, 1, r]
            act[i, r] = min(abs(tau) / lvec[LV_MVC, r], 1.0)
            out[i, r] = tau
    dt = lscal[L_DT]
    total_act = 0.0
    min_cap = 1e300
    for i in range(2):
        for r in range(5):
            tl = min(max(act[i, r], 0.0), 1.0)
            ma, mf, mr = m_a[i, r], m_f[i, r], m_r[i, r]
            if ma < tl:
                c = min(lscal[L_LD] * (tl - ma), lscal[L_LD] * mr)
            else:
                c = lscal[L_LR] * (tl - ma)
            rr = r_rate[i, r] * (lscal[L_REST] if tl <= 1e-3 else 1.0)
            f = f_rate[i, r]
            da = c - f * ma
            df = f * ma - rr * mf
            dr = -c + rr * mf
            ma = min(max(ma + dt * da, 0.0), 1.0)
            mf = min(max(mf + dt * df, 0.0), 1.0)
            mr = min(max(mr + dt * dr, 0.0), 1.0)
            tot = ma + mf + mr
            m_a[i, r], m_f[i, r], m_r[i, r] = ma / tot, mf / tot, mr / tot
            min_cap = min(min_cap, m_a[i, r] + m_r[i, r])
    for i in range(2):
        for r in range(5):
            total_act += act[i, r]
    acc[0] += total_act * dt
    acc[1] = max(acc[1], 1.0 - min_cap)


@njit(cache=True)
def _first_half(mp, dp, qpos, qvel, ctrl, site_xpos, site_xmat, sensordata, gi, fst, ist,
                arm_i, arm_f, bias_est, filt, null_t, xaxis, xanchor, jac, plat_i, plat_f,
                cst, vec, zod_fixed, k_m, d_m, haptic, effort, Yp_u, Yp_c, YF_u, YF_c, Om,
                win, e, x0d, off, fetched, ft_noise,
                x, v, q, w, F, xi, xid, jq,
                vd, wd, f, t, taud, taum, fn, fd, mu, attr, zod, whtel, misc):
    """Ports read -> strategy tick (or hold) -> joint and platform torques written."""
    qd = np.empty(7)
    for i in range(2):
        ai = arm_i[i]
        ps = ai[A_PALM]
        # palm Jacobian of the serial hinge chain, from the joint axes and anchors of the same
        # forward pass as the site pose: J_p = a x (p - anchor), J_r = a (what mj_jacSite
        # computes, in another summation order)
        for c in range(7):
            jn = ai[A_JNT + c]
            ax, ay, az = xaxis[jn, 0], xaxis[jn, 1], xaxis[jn, 2]
            dx = site_xpos[ps, 0] - xanchor[jn, 0]
            dy = site_xpos[ps, 1] - xanchor[jn, 1]
            dz = site_xpos[ps, 2] - xanchor[jn, 2]
            jac[i, 0, c] = ay * dz - az * dy
            jac[i, 1, c] = az * dx - ax * dz
            jac[i, 2, c] = ax * dy - ay * dx
            jac[i, 3, c], jac[i, 4, c], jac[i, 5, c] = ax, ay, az
            qd[c] = qvel[ai[7 + c]]
            jq[i, c] = qpos[ai[c]]
        for r in range(6):
            s = 0.0
            for c in range(7):
                s += jac[i, r, c] * qd[c]
            if r < 3:
                v[i, r] = s
            else:
                w[i, r - 3] = s
        ps = ai[A_PALM]
        for r in range(3):
            x[i, r] = site_xpos[ps, r]
        _mju_mat2quat(q[i].ctypes.data, site_xmat.ctypes.data + ps * 9 * 8)
        # F/T: raw + bias (+ noise), minus the tool's weight and the estimated bias, filtered
        fs, fa = ai[A_FT], ai[A_FORCE]
        mg = -GRAVITY_M_S2 * arm_f[i, A_MASS]
        alpha = arm_f[i, A_ALPHA]
        for r in range(3):
            raw = sensordata[fa + r] + arm_f[i, r]
            if arm_f[i, A_NOISE] > 0:
                raw += arm_f[i, A_NOISE] * ft_noise[i, r]
            g_sensor = site_xmat[fs, 6 + r] * mg  # R^T (0, 0, -m g)
            filt[i, r] = (1.0 - alpha) * filt[i, r] + alpha * (raw + g_sensor - bias_est[i, r])
        for r in range(3):
            F[i, r] = -(site_xmat[fs, 3 * r] * filt[i, 0] + site_xmat[fs, 3 * r + 1] *
                        filt[i, 1] + site_xmat[fs, 3 * r + 2] * filt[i, 2])
    for i in range(2):
        for r in range(5):
            xi[i, r] = qpos[plat_i[i, r]]
            xid[i, r] = qvel[plat_i[i, 5 + r]]
    mode, count, index, once, grasped = _k.tick(
        cst, vec, zod_fixed, k_m, d_m, haptic, effort, Yp_u, Yp_c, YF_u, YF_c, Om,
        ist[I_MODE], win, ist[I_COUNT], ist[I_INDEX], e, x0d, off, fetched,
        ist[I_ONCE] == 1, x, v, q, w, F, xi, xid, fst[F_DT],
        vd, wd, f, t, taud, taum, fn, fd, mu, attr, zod, whtel, misc)
    if mode >= 0:
        ist[I_MODE], ist[I_COUNT], ist[I_INDEX] = mode, count, index
        ist[I_ONCE] = 1 if once else 0
        ist[I_GRASPED] = 1 if grasped else 0
        ist[I_VALID] = 1
    else:  # SharedControl._hold: zero desired motion, damping on the finite feedback only
        ist[I_GRASPED] = 0
        ist[I_VALID] = 0
        for i in range(2):
            fn[i] = np.nan
            fd[i] = 0.0
            for r in range(3):
                vd[i, r] = 0.0
                wd[i, r] = 0.0
                attr[i, r] = np.nan
                vv = v[i, r] if math.isfinite(v[i, r]) else 0.0
                ww = w[i, r] if math.isfinite(w[i, r]) else 0.0
                f[i, r] = -fst[F_D2] * vv
                t[i, r] = -vec[_k.D_O, r] * ww
            for r in range(5):
                taud[i, r] = 0.0
                xx = xid[i, r] if math.isfinite(xid[i, r]) else 0.0
                taum[i, r] = min(max(-d_m[r] * xx, -effort[r]), effort[r])
    # tau = J^T W + N^T (K (q_rest - q) - D qdot), clipped (SimArm.command_wrench)
    for i in range(2):
        ai = arm_i[i]
        age = ist[I_AGE_L + i]
        J = jac[i]
        if age <= 0:
            jjt = J @ J.T
            for r in range(6):
                jjt[r, r] += 1e-4
            pinv = J.T @ np.linalg.inv(jjt)
            null_t[i] = np.eye(7) - J.T @ pinv.T
            age = 4
        ist[I_AGE_L + i] = age - 1
        post = np.empty(7)
        for c in range(7):
            post[c] = arm_f[i, A_KNS] * (arm_f[i, 10 + c] - jq[i, c]) - \
                arm_f[i, A_DNS] * qvel[ai[7 + c]]
        for c in range(7):
            tau = 0.0
            for r in range(3):
                tau += J[r, c] * f[i, r] + J[3 + r, c] * t[i, r]
            for k in range(7):
                tau += null_t[i, c, k] * post[k]
            lim = arm_f[i, 3 + c]
            ctrl[ai[14 + c]] = min(max(tau, -lim), lim)
    # platform torques plus the firmware's walls, clipped (SimPlatform.command_torque)
    for i in range(2):
        for r in range(5):
            xv = xi[i, r]
            over = abs(xv) - plat_f[2, r]
            sign = 1.0 if xv > 0 else (-1.0 if xv < 0 else 0.0)
            wall = -sign * plat_f[1, r] * over if over > 0 else 0.0
            ctrl[plat_i[i, 10 + r]] = min(max(taum[i, r] + wall, -plat_f[0, r]), plat_f[0, r])


@njit(cache=True)
def run_ticks(n, begin, mp, dp, qpos, qvel, ctrl, site_xpos, site_xmat, sensordata, xpos,
              xquat, gi, fst, ist, arm_i, arm_f, bias_est, filt, null_t, xaxis, xanchor, jac,
              plat_i, plat_f, cst, vec, zod_fixed, k_m, d_m, haptic, effort, Yp_u, Yp_c, YF_u, YF_c,
              Om, win, e, x0d, off, fetched, ft_noise,
              x, v, q, w, F, xi, xid, jq, vd, wd, f, t, taud, taum, fn, fd, mu, attr, zod,
              whtel, misc,
              use_legs, foot_given, xi_eq, lscal, lvec, act, m_a, m_f, m_r, f_rate, r_rate,
              leg_noise, leg_acc, screws_done, hand, log, log_mode, xfrc, opt_flags, pbuf,
              inputs):
    """Finish ``n`` ticks (feet, log row, physics, scale) and do the first half of the next.
    With ``begin`` the current tick's first half is done first. ``leg_noise`` (n, 2, 2, 5),
    ``ft_noise`` (n + 1, 2, 3) hold the standard normals of the ticks in this call. Where
    ``inputs`` has rows, each tick's ``ctrl`` and the object's applied wrench are recorded
    there (row = log row): replaying them with bare ``mj_step`` is the trial's physics floor."""
    foot = np.empty((2, 5))
    obj = gi[G_OBJECT]
    # k = -1: the current tick's first half only (with ``begin``); then, per tick, its
    # second half (feet, log row, physics, scale) and the next tick's first half
    for k in range(-1 if begin else 0, n):
        if k >= 0:
            if use_legs:
                legs_tick(xi, xid, xi_eq, lscal, lvec, act, m_a, m_f, m_r, f_rate, r_rate,
                          leg_noise[k], foot, leg_acc)
            else:
                for i in range(2):
                    for r in range(5):
                        foot[i, r] = foot_given[i, r]
            for i in range(2):
                for r in range(5):
                    if not math.isfinite(foot[i, r]):
                        foot[i, r] = 0.0
                    ctrl[plat_i[i, 15 + r]] = foot[i, r]
            if gi[G_HANDS] == 1 and obj >= 0:  # DigitalTwin.apply_object_wrench, NaN -> 0
                for r in range(6):
                    xfrc[obj, r] = hand[r] if math.isfinite(hand[r]) else 0.0
            row_n = ist[I_LOG_N]
            if row_n < log.shape[0]:
                row = log[row_n]
                row[0] = fst[F_TIME] - fst[F_T0]
                row[1] = ist[I_GRASPED]
                m = ist[I_MODE]
                row[2] = 1.0 if (m == 1 or m == 2) else 0.0
                row[3] = ist[I_VALID]
                if obj >= 0:
                    for r in range(3):
                        row[4 + r] = xpos[obj, r]
                    for r in range(4):
                        row[7 + r] = xquat[obj, r]
                row[11] = fst[F_SCALE]
                row[12] = screws_done
                for r in range(6):
                    row[13 + r] = hand[r]
                c = 19
                for i in range(2):
                    row[c] = fn[i]
                    row[c + 1] = fd[i]
                    c += 2
                    for r in range(3):
                        row[c + r] = x[i, r]
                        row[c + 3 + r] = attr[i, r]
                        row[c + 6 + r] = vd[i, r]
                        row[c + 12 + r] = v[i, r]
                    qw, qx, qy, qz = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
                    row[c + 9] = 2 * (qx * qz + qw * qy)
                    row[c + 10] = 2 * (qy * qz - qw * qx)
                    row[c + 11] = 1 - 2 * (qx ** 2 + qy ** 2)
                    c += 15
                    for r in range(7):
                        row[c + r] = jq[i, r]
                    c += 7
                    for r in range(5):
                        row[c + r] = xi[i, r]
                        row[c + 5 + r] = taud[i, r]
                        row[c + 10 + r] = taum[i, r]
                        row[c + 15 + r] = foot[i, r]
                    c += 20
                log_mode[row_n] = ist[I_MODE]
                ist[I_LOG_N] = row_n + 1
                if row_n < inputs.shape[0]:
                    nu = ctrl.shape[0]
                    for r in range(nu):
                        inputs[row_n, r] = ctrl[r]
                    if obj >= 0:
                        for r in range(6):
                            inputs[row_n, nu + r] = xfrc[obj, r]
            _physics(mp, dp, gi[G_SUBSTEPS], gi[G_LAZY_SENSORS] == 1, opt_flags)
            for _ in range(gi[G_SUBSTEPS]):
                fst[F_TIME] += fst[F_PHYS_DT]  # what mj_step does to d.time
            raw = sensordata[gi[G_SCALE]] / GRAVITY_M_S2
            fst[F_SCALE] += fst[F_SCALE_A] * (raw - fst[F_SCALE])
        _first_half(mp, dp, qpos, qvel, ctrl, site_xpos, site_xmat, sensordata, gi, fst, ist,
                    arm_i, arm_f, bias_est, filt, null_t, xaxis, xanchor, jac, plat_i, plat_f,
                    cst, vec, zod_fixed, k_m, d_m, haptic, effort, Yp_u, Yp_c, YF_u, YF_c, Om,
                    win, e, x0d, off, fetched, ft_noise[k + 1], x, v, q, w, F, xi, xid, jq,
                    vd, wd, f, t, taud, taum, fn, fd, mu, attr, zod, whtel, misc)
    _write_percept(pbuf, x, xi, xid, taum, xpos, xquat, obj, fst, ist)
    return n


@njit(cache=True)
def _draw_normals(rng, out):
    """``out[...] = rng.standard_normal(out.shape)``, element by element in C order."""
    flat = out.reshape(-1)
    for k in range(flat.shape[0]):
        flat[k] = rng.standard_normal()


@njit(cache=True)
def run_planned(limit, begin, every, head, mid, legs_mid, leg_acc, tail, inputs, s, rng,
                leg_rng, twin_rng, noise_std, ft, dummy25):
    """Up to ``limit`` ticks of :func:`run_ticks` with the virtual participant's planning
    layer compiled (:func:`fourarm.operator.fastplan.plan` on the state ``s``) every
    ``every`` ticks: ``FastDriver.advance``'s loop without Python in between. Stops after one
    tick once the participant is done. With ``begin`` the first tick's first half is done
    first (``FastDriver.first_half``; one entry point, one compilation). F/T noise is drawn
    from ``twin_rng`` per tick as ``FastDriver._ft_block`` does (into ``ft``, at least
    ``every`` + 1 rows). Returns the number of ticks run."""
    iv = s.iv
    pbuf = tail[4]
    ran = 0
    if begin:
        if noise_std > 0:
            _draw_normals(twin_rng, ft[0:1])
        run_ticks(0, True, *head, ft, *mid, True, dummy25, s.xi_eq, *legs_mid,
                  s.leg_noise[0:0], leg_acc, float(iv[_fp.I_SCREWS_DONE]), s.hand, *tail,
                  inputs)
    while ran < limit:
        k = iv[_fp.I_TICK] % every
        if k == 0:
            _fp.plan(s, pbuf, rng, leg_rng)
        n = 1 if iv[_fp.I_DONE] == 1 else min(every - k, limit - ran)
        if noise_std > 0:
            _draw_normals(twin_rng, ft[1:1 + n])
        run_ticks(n, False, *head, ft, *mid, True, dummy25, s.xi_eq, *legs_mid,
                  s.leg_noise[k:k + n], leg_acc, float(iv[_fp.I_SCREWS_DONE]), s.hand, *tail,
                  inputs)
        iv[_fp.I_TICK] += n
        ran += n
        if iv[_fp.I_DONE] == 1:
            break
    return ran


@njit(cache=True)
def replay_participant(s, bufs, xi, xid, lscal, lvec, act, m_a, m_f, m_r, f_rate, r_rate,
                       leg_acc, rng, leg_rng, every, with_legs):
    """The compiled participant alone over recorded percepts (``fourarm bench``): its
    planning layer on ``bufs[k]`` (percept buffers) every ``every`` ticks from the first,
    and with ``with_legs`` the legs on the felt pose ``xi[k]``, ``xid[k]`` every tick."""
    foot = np.empty((2, 5))
    for k in range(bufs.shape[0]):
        j = k % every
        if j == 0:
            _fp.plan(s, bufs[k], rng, leg_rng)
        if with_legs:
            legs_tick(xi[k], xid[k], s.xi_eq, lscal, lvec, act, m_a, m_f, m_r, f_rate, r_rate,
                      s.leg_noise[j], foot, leg_acc)
    return bufs.shape[0]




@njit(cache=True)
def _write_percept(pbuf, x, xi, xid, taum, xpos, xquat, obj, fst, ist):
    for i in range(2):
        for r in range(3):
            pbuf[P_PALMS + 3 * i + r] = x[i, r]
        for r in range(5):
            pbuf[P_XI + 5 * i + r] = xi[i, r]
            pbuf[P_XID + 5 * i + r] = xid[i, r]
            pbuf[P_TAU + 5 * i + r] = taum[i, r]
    for r in range(3):
        pbuf[P_OBJ + r] = xpos[obj, r] if obj >= 0 else np.nan
    for r in range(4):
        pbuf[P_QUAT + r] = xquat[obj, r] if obj >= 0 else (1.0 if r == 0 else 0.0)
    pbuf[P_SCALE] = fst[F_SCALE]
    pbuf[P_T] = fst[F_TIME] - fst[F_T0]
    pbuf[P_MODE] = ist[I_MODE]


class FastDriver:
    """Runs a :class:`fourarm.sim.loop.ClosedLoop` through :func:`run_ticks`.

    Takes over the loop's state (strategy state, F/T filters, null-space projectors, scale
    display) when created; from then on the loop advances only through
    ``ClosedLoop.advance``. Operators with a planning layer (``plan``, ``plan_every``,
    ``legs_constants``: the virtual participant) are called once per planning period, their
    legs run compiled every tick; any other operator's ``act`` is called every tick.
    """

    def __init__(self, loop):
        self.loop = weakref.proxy(loop)  # the loop owns the driver; no reference cycle
        tw = loop.twin
        m, d = tw.model, tw.data
        sc, st = loop.strategy, loop.state
        self.mp, self.dp = m._address, d._address
        self.views = (d.qpos, d.qvel, d.ctrl, d.site_xpos, d.site_xmat, d.sensordata, d.xpos,
                      d.xquat)
        hands = hasattr(loop.operator, "hands") and tw.has_object
        self.opt_flags = disable_flags_view(m)
        lazy = self.opt_flags is not None
        if not lazy:
            self.opt_flags = np.zeros(1, dtype=np.int32)
        self.gi = np.array((tw.object_body if tw.has_object else -1, tw.scale_adr,
                            tw.substeps, m.nv, int(hands), int(lazy)), dtype=np.int64)
        fst = np.zeros(N_FST)
        fst[F_SCALE] = tw.scale_reading_kg()
        fst[F_T0] = tw.t0
        fst[F_DT] = loop.dt
        fst[F_SCALE_A] = loop.dt / (SCALE_DISPLAY_TAU_S + loop.dt)
        fst[F_D2] = sc.d2
        fst[F_TIME] = d.time
        fst[F_PHYS_DT] = m.opt.timestep
        self.fst = fst
        ist = np.zeros(N_IST, dtype=np.int64)
        ist[I_MODE] = _k.MODE_CODES[st.mode]
        ist[I_COUNT], ist[I_INDEX] = st.window_count, st.window_index
        ist[I_ONCE] = int(st.has_grasped_once)
        ist[I_VALID] = 1
        ist[I_LOG_N] = loop.log.n
        arm_i = np.zeros((2, N_ARM_I), dtype=np.int64)
        arm_f = np.zeros((2, N_ARM_F))
        for i, a in enumerate(tw.arms):
            arm_i[i, 0:7], arm_i[i, 7:14], arm_i[i, 14:21] = a.qadr, a.dadr, a.act
            arm_i[i, A_PALM], arm_i[i, A_FT], arm_i[i, A_FORCE] = a.palm_site, a.ft_site, \
                a.force_adr
            arm_i[i, A_JNT:A_JNT + 7] = a.joint_ids
            arm_f[i, 0:3], arm_f[i, 3:10], arm_f[i, 10:17] = a.sensor_bias, a.tau_limit, a.q_rest
            arm_f[i, A_MASS], arm_f[i, A_ALPHA] = a.tool_mass, a.alpha
            arm_f[i, A_KNS], arm_f[i, A_DNS], arm_f[i, A_NOISE] = a.k_ns, a.d_ns, a.noise_std
            ist[I_AGE_L + i] = a._null_age
        self.arm_i, self.arm_f = arm_i, arm_f
        self.ist = ist
        self.noise_std = float(arm_f[:, A_NOISE].max())
        self.bias_est = np.array([a.bias_estimate for a in tw.arms], dtype=float)
        self.filt = np.array([a.filtered for a in tw.arms], dtype=float)
        self.null_t = np.array([a._null_t for a in tw.arms], dtype=float)
        self.jac = np.zeros((2, 6, 7))
        plat_i = np.zeros((2, 20), dtype=np.int64)
        for i, pf in enumerate(tw.platforms):
            plat_i[i] = np.concatenate((pf.qadr, pf.dadr, pf.motor, pf.foot))
        pf0 = tw.platforms[0]
        self.plat_i = plat_i
        self.plat_f = np.array((pf0.effort, pf0.wall_k, pf0.wall_start), dtype=float)
        self.consts = (sc._cst, sc._vec, sc.z_od, sc.k_m, sc.d_m, sc.haptic_limit,
                       sc.effort_limit, sc.Yp_u, sc.Yp_c, sc.YF_u, sc.YF_c, sc.Omega)
        self.sstate = (np.array(st.window_n, dtype=float), np.array(st.damping_dir, float),
                       np.array(st.distance_latched_m, float),
                       np.array(st.center_offset_m, float),
                       np.array([float(f) for f in st.fetched]))
        z = np.zeros
        self.obs = (z((2, 3)), z((2, 3)), z((2, 4)), z((2, 3)), z((2, 3)), z((2, 5)),
                    z((2, 5)), z((2, 7)))
        self.out = (z((2, 3)), z((2, 3)), z((2, 3)), z((2, 3)), z((2, 5)), z((2, 5)), z(2),
                    z(2), z(2), z((2, 3)), z((2, 3)), z(2), z(3))
        op = loop.operator
        self.planner = all(hasattr(op, a) for a in ("plan", "plan_every", "legs_constants"))
        # the participant's own planning layer (not a replaced ``plan``) runs compiled
        # (``fourarm.operator.fastplan``) unless the loop asks for the Python one
        self.compiled_planner = (self.planner and getattr(loop, "compiled_planner", True)
                                 and tw.has_object and _fp.can_compile(op))
        self.plan_state = None
        if self.planner:
            self.lscal, self.lvec = op.legs_constants()
        else:
            self.lscal, self.lvec = z(7), z((5, 5))
        self._dummy25 = z((2, 5))
        self._dummy_noise = z((1, 2, 2, 5))
        self._ft_noise = z((1, 2, 3))
        self.hand = z(6)
        self.inputs = z((0, 0))
        self.begun = False
        # the arguments of run_ticks that are the same arrays at every call
        self._head = (self.mp, self.dp, *self.views, self.gi, self.fst, self.ist, self.arm_i,
                      self.arm_f, self.bias_est, self.filt, self.null_t, d.xaxis, d.xanchor,
                      self.jac, self.plat_i, self.plat_f, *self.consts, *self.sstate)
        self._mid = (*self.obs, *self.out)
        self.pbuf = np.zeros(N_P)
        self._tail = (loop.log.data, loop.log.mode_codes, d.xfrc_applied, self.opt_flags,
                      self.pbuf)

    def record_inputs(self) -> np.ndarray:
        """Start recording every tick's ``ctrl`` (nu) and object wrench (6) (benchmarks)."""
        m = self.loop.twin.model
        self.inputs = np.zeros((self.loop.n_ticks, m.nu + 6))
        return self.inputs

    # ------------------------------------------------------------------

    def percept(self):
        """What the operator perceives now (``ClosedLoop.percept`` of the reference path)."""
        b = self.pbuf.copy()  # written by the kernel at the end of each call; views below
        return Percept(float(b[P_T]), b[P_PALMS:P_OBJ].reshape(2, 3), b[P_OBJ:P_QUAT],
                       b[P_QUAT:P_SCALE], float(b[P_SCALE]), b[P_XI:P_XID].reshape(2, 5),
                       b[P_XID:P_TAU].reshape(2, 5), b[P_TAU:P_T].reshape(2, 5),
                       _k.MODE_NAMES[int(b[P_MODE])])

    def ist_mode(self) -> int:
        return int(self.ist[I_MODE])

    def _ft_block(self, n: int, begin: bool) -> np.ndarray:
        if self.noise_std <= 0:
            if self._ft_noise.shape[0] < n + 1:
                self._ft_noise = np.zeros((n + 1, 2, 3))
            return self._ft_noise
        block = np.zeros((n + 1, 2, 3))
        rng = self.loop.twin.rng
        if begin:
            block[0] = rng.standard_normal((2, 3))
        block[1:] = rng.standard_normal((n, 2, 3))
        return block

    def run(self, n: int, foot: np.ndarray | None, leg_noise: np.ndarray | None,
            screws_done: float) -> None:
        """Finish ``n`` ticks (see :func:`run_ticks`): the operator's legs when ``foot`` is
        None, else the given foot forces (2, 5)."""
        op = self.loop.operator
        use_legs = foot is None
        if use_legs:
            fat = op.fatigue
            legs = (op.xi_eq, self.lscal, self.lvec, op.activation, fat.m_a, fat.m_f, fat.m_r,
                    fat.f, fat.r, leg_noise, op.leg_acc)
            foot = self._dummy25
        else:
            z = self._dummy25
            legs = (z, self.lscal, self.lvec, z, z, z, z, z, z, self._dummy_noise, np.zeros(2))
        begin = not self.begun
        self.begun = True
        run_ticks(n, begin, *self._head, self._ft_block(n, begin), *self._mid, use_legs, foot,
                  *legs, float(screws_done), self.hand, *self._tail, self.inputs)

    def first_half(self) -> None:
        """The ports and strategy of the current tick (before the operator acts)."""
        if not self.begun:
            if self.compiled_planner:
                self.begun = True
                self._run_planned(0, True)
            else:
                self.run(0, self._dummy25, None, 0.0)
            self.sync()

    def sync(self) -> None:
        """Copy what the loop object exposes (log length, mode, last platform command, scale
        display) from the kernel's state."""
        loop = self.loop
        loop.log.n = int(self.ist[I_LOG_N])
        loop.twin._scale_display = float(self.fst[F_SCALE])
        loop.mode = _k.MODE_NAMES[self.ist_mode()]
        loop.last_tau_m = self.out[5].copy()

    def advance(self, max_ticks: int, ticks_left: int) -> int:
        """Up to ``max_ticks`` (and ``ticks_left``) ticks; see ``ClosedLoop.advance``."""
        loop, op = self.loop, self.loop.operator
        hands = getattr(op, "hands", None) if loop.twin.has_object else None
        hand = self.hand
        limit = min(max_ticks, ticks_left)
        done = 0
        if self.plan_state is not None and not self.compiled_planner:
            raise RuntimeError("the compiled planner owns the participant's state of this "
                               "trial; it cannot go back to the Python plan")
        if self.compiled_planner:
            done = self._advance_compiled(limit)
        elif self.planner:
            every = op.plan_every
            fat = op.fatigue
            legs_mid = (self.lscal, self.lvec, op.activation, fat.m_a, fat.m_f, fat.m_r,
                        fat.f, fat.r)
            head, mid, tail = self._head, self._mid, self._tail
            ft0 = self._ft_block(0, False) if self.noise_std <= 0 else None
            while done < limit:
                k = op._tick % every
                if k == 0:
                    op.plan(self.percept())
                    if hands is not None:  # applied in the kernel, NaN -> 0
                        hf, ht = hands()
                        loop.hand = (hf, ht)
                        hand[:3], hand[3:] = hf, ht
                n = 1 if op.done else min(every - k, limit - done)
                if ft0 is None or ft0.shape[0] < n + 1:
                    ft0 = self._ft_block(n, False)
                run_ticks(n, False, *head, ft0, *mid, True, self._dummy25, op.xi_eq, *legs_mid,
                          op.leg_noise[k:k + n], op.leg_acc, float(op.screws_done), hand,
                          *tail, self.inputs)
                if self.noise_std > 0:
                    ft0 = None
                op._tick += n
                done += n
                if op.done:
                    break
        else:
            while done < limit:
                foot = np.asarray(op.act(self.percept(), loop.rng), dtype=float)
                if hands is not None:
                    hf, ht = hands()
                    loop.hand = (hf, ht)
                    hand[:3], hand[3:] = hf, ht
                self.run(1, foot, None, getattr(op, "screws_done", 0))
                done += 1
                if getattr(op, "done", False):
                    break
        self.sync()
        return done

    def _advance_compiled(self, limit: int) -> int:
        """``advance`` with the planning layer compiled (:func:`run_planned`)."""
        ran = self._run_planned(limit, False)
        loop = self.loop
        _fp.unpack(self.plan_state, loop.operator)
        loop.hand = (self.hand[:3].copy(), self.hand[3:].copy())
        return ran

    def _run_planned(self, limit: int, begin: bool) -> int:
        loop, op = self.loop, self.loop.operator
        every = op.plan_every
        if self.plan_state is None:
            self.plan_state = _fp.pack(op, self.hand, loop.n_ticks // every + 2)
            self._ft_planned = np.zeros((every + 1, 2, 3))
        fat = op.fatigue
        legs_mid = (self.lscal, self.lvec, op.activation, fat.m_a, fat.m_f, fat.m_r, fat.f,
                    fat.r)
        return int(run_planned(limit, begin, every, self._head, self._mid, legs_mid,
                               op.leg_acc, self._tail, self.inputs, self.plan_state, op.rng,
                               op.leg_rng, loop.twin.rng, self.noise_std, self._ft_planned,
                               self._dummy25))


@njit(cache=True)
def replay_inputs(mp, dp, ctrl, xfrc, inputs, n_ticks, obj, substeps, lazy_sensors,
                  opt_flags):
    """Bare physics: the recorded ``ctrl`` and object wrench of each tick, ``substeps``
    ``mj_step`` calls per tick, nothing else (the floor ``fourarm bench`` compares against)."""
    nu = ctrl.shape[0]
    for k in range(n_ticks):
        for r in range(nu):
            ctrl[r] = inputs[k, r]
        if obj >= 0:
            for r in range(6):
                xfrc[obj, r] = inputs[k, nu + r]
        _physics(mp, dp, substeps, lazy_sensors, opt_flags)


# ---------------------------------------------------------------------- numba's on-disk cache

def _flush_stale_caches(cache_dir: str | None = None, dispatchers=None) -> bool:
    """numba keys a cached function on its own source file only, but ``run_ticks``,
    ``run_planned`` and ``fastplan.plan`` compile in code and constants from other files (the
    strategy kernel, the planner, the participant's constants). When any of those files
    changes, flush the cached machine code of all three modules' functions so that it is
    compiled afresh; a digest of the files is kept in numba's cache directory (``cache_dir``
    and ``dispatchers`` replace the real ones in tests). Returns whether it flushed."""
    import hashlib
    import inspect
    import sys

    from fourarm.operator import participant

    modules = (sys.modules[__name__], _fp, _k, participant)
    digest = hashlib.sha256(b"".join(open(m.__file__, "rb").read() for m in modules))
    if dispatchers is None:
        dispatchers = [obj for m in modules[:3] for _, obj in inspect.getmembers(m)
                       if getattr(obj, "_cache", None) is not None and hasattr(obj, "py_func")]
    try:
        if cache_dir is None:
            cache_dir = run_ticks._cache.cache_path
        with open(os.path.join(cache_dir, "fourarm-kernels.sha256"), "a+") as f:
            f.seek(0)
            if f.read() == digest.hexdigest():
                return False
            for disp in dispatchers:
                disp._cache.flush()
            f.seek(0)
            f.truncate()
            f.write(digest.hexdigest())
        return True
    except (OSError, AttributeError):  # no cache directory: numba compiles in memory
        return False


_flush_stale_caches()
