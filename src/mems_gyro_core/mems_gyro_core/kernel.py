# Copyright 2026 The mems_gyro Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The closed loop of M gyros, compiled: the engine's schedule with members innermost.

One call advances lanes (members) m0..m1-1 over loop samples k0..k0+nk-1.
For every sample it runs, lane by lane, exactly what the step objects run
for that sample, in the engine's order (:func:`mems_gyro_core.engine.run_loop`):
the plant's measurement, the compensator, ``u = u_C - f_hat``, the
conventional demodulator, the plant's exact ZOH step, the add-on's band-pass
and adaptation law; the arithmetic is :mod:`mems_gyro_core.loop_math`'s,
inlined.  What the schedule decides (a compensation due, an output interval
closing, a block ending) is the same for every lane and is decided once per
sample, outside the lane loops.

Members innermost, because each member is one long dependency chain (the
loop's state recurrence): with the lanes of a sample side by side, the
compiler vectorises across members (an ensemble becomes throughput-bound)
and the out-of-order core interleaves a few members' chains (a triad costs
little more than one gyro).  The lanes' mutable state is copied into arrays
the kernel allocates itself, which the compiler knows alias nothing, so it
may vectorise; the filters' section counts are compile-time constants (the
lengths of tuple arguments), so their loops unroll inside the lane loop.  The
noise draws (numpy's PCG64 and ziggurat, :mod:`mems_gyro_core.normals`) run
in a lane loop of their own before the arithmetic.
"""

from __future__ import annotations

import numpy as np

from . import loop_math
from .jit import jit_inline, jit_kernel
from .kernel_device import (carrier_lane, D_ALPHA, D_AMP_T, D_K0, D_K1, D_K2, D_K3, D_K4, D_K5,
                            D_K6, D_K7, D_PHI, D_WY, perturbed_lane)
from .normals import standard_normal

# the loop_math functions the kernel inlines (the plain ones are what the step objects call)
_sos = jit_inline(loop_math.sos_section)
_measure = jit_inline(loop_math.plant_measurement)
_drift = jit_inline(loop_math.drifted_cross_stiffness)
_advance = jit_inline(loop_math.plant_advance)
_c_in = jit_inline(loop_math.controller_input)
_c_out = jit_inline(loop_math.controller_output)
_demod_in = jit_inline(loop_math.demodulator_inputs)
_theta = jit_inline(loop_math.theta_from_si)
_a_in = jit_inline(loop_math.addon_input)
_law = jit_inline(loop_math.adaptation_law)
_si = jit_inline(loop_math.estimates_si)
_end = jit_inline(loop_math.interval_end)
_mean = jit_inline(loop_math.interval_mean)
_adc = jit_inline(loop_math.adc_quantise)
_flim = jit_inline(loop_math.force_limit)
_car_state = jit_inline(loop_math.carrier_state)
_car_phase = jit_inline(loop_math.carrier_phase)
_fresp = jit_inline(loop_math.forcing_response)
# the drive loop's (drive.enabled)
_coupled = jit_inline(loop_math.coupled_advance)
_d_force = jit_inline(loop_math.drive_force)
_d_force_si = jit_inline(loop_math.drive_force_si)
_d_mix = jit_inline(loop_math.drive_mix)
_d_update = jit_inline(loop_math.drive_update)
_d_ref = jit_inline(loop_math.drive_reference)
_d_si = jit_inline(loop_math.drive_outputs_si)
_length_si = jit_inline(loop_math.length_si)
_pv = jit_inline(loop_math.phase_value)
# the mode tuner's (tuner.enabled)
_t_power = jit_inline(loop_math.tuner_power)
_t_update = jit_inline(loop_math.tuner_update)
_t_volt = jit_inline(loop_math.tuner_voltage)
_t_delta = jit_inline(loop_math.tuning_delta)
_t_mis = jit_inline(loop_math.sense_mismatch)

# per-lane coefficients: cf[row, m]; the filters' sections follow (5 rows each:
# b0 b1 b2 a1 a2), compensator, low-pass, band-pass
(C_A11, C_A12, C_A21, C_A22, C_B1, C_B2, C_L11, C_L21, C_L22,
 C_INV_FORCE_P, C_INV_W0_P, C_DXY, C_X, C_WXY, C_SN, C_Q0,
 C_INV_Q0, C_FORCE_UNIT, C_INV_W0_C, C_W0_C,
 C_W0_D, C_HALF_W0_D,
 C_INV_FORCE_A, C_W0_A, C_HALF_W0_A,
 # issue 10: the sense-position ADC (1/lsb, lsb, lowest and highest code) and the actuator's
 # saturation; used only when the compile-time switches adc_t / lim_t are on
 C_ADC_INV, C_ADC_LSB, C_ADC_MIN, C_ADC_MAX, C_UMAX,
 N_COEF) = range(31)
# per-lane tables by drive phase: tab[row, p, m]
(T_FC0, T_FC1, T_FS0, T_FS1, T_FR, T_FQ, T_DR, T_DQ, T_LR, T_LQ, N_TAB) = range(11)
# per-lane state: st[row, m]; the filters' states follow (2 rows each: z0 z1),
# compensator, low-pass of the rate, of the quadrature, band-pass
(S_Y, S_V, S_THR, S_THQ, S_RH, S_QH, S_ACR, S_ACQ, S_AAR, S_AAQ, S_BIR, S_BIQ,
 N_STATE) = range(13)
# per-sample inputs of a lane: x[row, m]
X_N, X_W1, X_W2, X_RATE, N_X = range(5)
# the schedule, the same for every lane: sched[i]
(K_P, K_BC, K_BI, K_JA, K_CA, K_LA, K_JB, K_CB, K_LB, N_SCHED) = range(10)
#: lane widths a call may have: a call computes W lanes (its members, then idle
#: lanes of zero coefficients and state, which stay exactly zero); W is a
#: compile-time constant (the length of a tuple argument), so the lane loop has
#: no remainder and the compiler knows how far apart the rows of a lane array are.
#: A single gyro gets W = 1: its sample is one dependency chain, which idle
#: lanes beside it would only slow down (by a quarter, in R1 with noise)
LANE_WIDTHS = (1, 4, 16, 64)
LANES = LANE_WIDTHS[-1]
# rows of the outputs: estimates (A, with the drive loop's at the end) and imu (B)
A_CONV_R, A_CONV_Q, A_RATE, A_QUAD, A_DAMP, A_DFREQ, A_DERR, N_A = range(8)
B_RATE, B_QUAD, N_B = range(3)

# -- the drive loop's block (drive.enabled; issue 11), present only when the drive low-pass has
# sections (nd > 0, a compile-time constant): coefficient rows after the filters' sections
# (then the I/Q low-pass sections, 5 rows each), state rows after the filters' states (then the
# I and Q low-pass states, 2 rows per section each), three inputs after the sample's inputs.
# The coupled plant's matrices: Phi0, Phi1 (16 rows each, row-major), Gamma0, Gamma1 (8), the
# noise factor (10); then the drive controller's and its consumers' numbers.
DR_PHI0 = 0
DR_PHI1 = 16
DR_GAM0 = 32
DR_GAM1 = 40
DR_CHOL = 48
(DR_INV_FORCE, DR_INV_W0, DR_SNX, DR_CD, DR_SD, DR_H, DR_WC, DR_KP, DR_KIH, DR_X, DR_FFF, DR_KPA,
 DR_KIAH, DR_FMAX, DR_CA, DR_SA, DR_EPS2, DR_INV_Q0, DR_Q0, DR_FORCE_UNIT, DR_HZ,
 DR_FR_A, DR_FR_B, DR_FQ_A, DR_FQ_B, DR_INV_XM, DR_FLOOR, DR_DR_A, DR_DR_B, DR_DQ_A, DR_DQ_B,
 DR_LR_A, DR_LR_B, DR_LQ_A, DR_LQ_B, N_DCOEF) = range(58, 58 + 36)
(SD_X, SD_VX, SD_C, SD_S, SD_WI, SD_FI, SD_F, SD_AMP, SD_ACA, SD_ACF, SD_ACE, N_DSTATE) = range(12)
XD_NX, XD_W3, XD_W4, N_XD = range(4)

# -- the mode tuner's block (tuner.enabled; issue 11), present only when its band-pass has
# sections (nt > 0, compile time): coefficient rows after the drive's block (then the band-pass
# sections), state rows after the drive's (then the band-pass states); the pending command
# (computed at a half-period's end, applied staleness samples later) is state, so it crosses
# calls
(TC_INV_FORCE, TC_GAIN, TC_MAXSTEP, TC_MAXBOOST, TC_DITHER, TC_VB2, TC_INVK, TC_VMIN, TC_VMAX,
 TC_PUNIT, TC_W2B, TC_KAPPA, TC_PVB2, TC_PVMIN, TC_PVMAX, N_TCOEF) = range(16)
(TS_ACC, TS_CENTER, TS_BOOST, TS_RUN, TS_SIGN, TS_JPLUS, TS_DK, TS_PV, TS_PSHIFT, TS_PPOWER,
 N_TSTATE) = range(11)
# rows of the tuner's outputs, one per command applied: out_c[j, row, m]
O_VOLT, O_SHIFT, O_POWER, O_MISMATCH, N_O = range(5)


@jit_inline
def drive_coefficient_row0(nc, nl, nb):
    """First row of the drive loop's coefficients in ``cf`` (after the filters' sections)."""
    return N_COEF + 5 * (nc + nl + nb)


@jit_inline
def tuner_coefficient_row0(nc, nl, nb, nd=0):
    """First row of the tuner's coefficients in ``cf`` (after the drive's block)."""
    return drive_coefficient_row0(nc, nl, nb) + (N_DCOEF + 5 * nd if nd else 0)


@jit_inline
def coefficient_rows(nc, nl, nb, nd=0, nt=0):
    """Rows of ``cf``: the coefficients, the three filters' sections, the drive's, the tuner's."""
    return tuner_coefficient_row0(nc, nl, nb, nd) + (N_TCOEF + 5 * nt if nt else 0)


@jit_inline
def drive_state_row0(nc, nl, nb):
    """First row of the drive loop's state in ``st`` (after the filters' states)."""
    return N_STATE + 2 * (nc + 2 * nl + nb)


@jit_inline
def tuner_state_row0(nc, nl, nb, nd=0):
    """First row of the tuner's state in ``st`` (after the drive's block)."""
    return drive_state_row0(nc, nl, nb) + (N_DSTATE + 4 * nd if nd else 0)


@jit_inline
def state_rows(nc, nl, nb, nd=0, nt=0):
    """Rows of ``st``: the state, the four filters' two-word states, the drive's, the tuner's."""
    return tuner_state_row0(nc, nl, nb, nd) + (N_TSTATE + 2 * nt if nt else 0)


@jit_inline
def state_row0(nc, nl, nb, nd=0, nt=0):
    """First state row of the lane buffer (the coefficients come first)."""
    return coefficient_rows(nc, nl, nb, nd, nt)


@jit_inline
def input_row0(nc, nl, nb, nd=0, nt=0):
    """First row of a sample's inputs (noise draws, rate) in the lane buffer."""
    return state_row0(nc, nl, nb, nd, nt) + state_rows(nc, nl, nb, nd, nt)


@jit_inline
def table_row0(nc, nl, nb, nd=0, nt=0):
    """First row of the drive phase's tables in the lane buffer; the buffer's last rows."""
    return input_row0(nc, nl, nb, nd, nt) + N_X + (N_XD if nd else 0)


@jit_inline
def _section(b, row, m):  # pragma: no cover - compiled
    return (b[row, m], b[row + 1, m], b[row + 2, m], b[row + 3, m], b[row + 4, m])


@jit_inline
def _filter(b, x, sec0, st0, ns, m):  # pragma: no cover - compiled
    """Run a filter's ``ns`` sections (coefficient rows from sec0, state rows from st0) on x."""
    for j in range(ns):
        r = st0 + 2 * j
        x, b[r, m], b[r + 1, m] = _sos(_section(b, sec0 + 5 * j, m), b[r, m], b[r + 1, m], x)
    return x


@jit_inline
def _rows2(b, r, m):  # pragma: no cover - compiled
    """Rows r, r + 1 of lane m as a tuple (so _rows4, _rows8, ...: a coefficient group)."""
    return (b[r, m], b[r + 1, m])


@jit_inline
def _rows4(b, r, m):  # pragma: no cover - compiled
    return (b[r, m], b[r + 1, m], b[r + 2, m], b[r + 3, m])


@jit_inline
def _rows8(b, r, m):  # pragma: no cover - compiled
    return (b[r, m], b[r + 1, m], b[r + 2, m], b[r + 3, m],
            b[r + 4, m], b[r + 5, m], b[r + 6, m], b[r + 7, m])


@jit_inline
def _rows10(b, r, m):  # pragma: no cover - compiled
    return (b[r, m], b[r + 1, m], b[r + 2, m], b[r + 3, m], b[r + 4, m],
            b[r + 5, m], b[r + 6, m], b[r + 7, m], b[r + 8, m], b[r + 9, m])


@jit_inline
def _rows16(b, r, m):  # pragma: no cover - compiled
    return (b[r, m], b[r + 1, m], b[r + 2, m], b[r + 3, m],
            b[r + 4, m], b[r + 5, m], b[r + 6, m], b[r + 7, m],
            b[r + 8, m], b[r + 9, m], b[r + 10, m], b[r + 11, m],
            b[r + 12, m], b[r + 13, m], b[r + 14, m], b[r + 15, m])


#: the lane width whose calls copy drive phase p's tables into the lane buffer each sample
#: (the triad's); one lane, and 16 or more, read them in place (_tab)
TABLES_COPIED_AT = 4


@jit_inline
def _tables_copied(W):
    """
    Whether a call of W lanes copies drive phase p's tables into ``b`` each sample.

    One lane, and W >= 16, read ``t[p]`` in place.  The triad's W = 4 lane
    loop is too short for the loop vectoriser's run-time alias checks, so it
    vectorises only on ``b`` alone, a load of ``t`` being a possible alias of
    a store to ``b``: there the copy (:func:`_copy_tables`) pays, the triad
    took longer in place.  From 16 lanes the vectoriser checks ``t`` against
    ``b`` at the loop's entry, and a copy of ten rows of W per sample costs
    more than it gives (the ensemble took longer with it).
    """
    return W == TABLES_COPIED_AT


@jit_inline
def _copy_tables(b, ot, t, p):  # pragma: no cover - compiled
    """
    Drive phase p's ten table rows of four lanes into ``b`` from row ``ot``.

    Each row's four loads come before its four stores, so that they are one
    vector load and one vector store.  A loop of a load and a store per lane
    stays scalar: the compiler may not move the next load above a store to
    ``b`` that might alias it, and that scalar copy was a fifth of the
    triad's sample.  Four lanes written out (``_COPY_TABLES_LANES``, checked
    against ``TABLES_COPIED_AT`` when the module loads).
    """
    for r in range(N_TAB):
        v0, v1, v2, v3 = t[p, r, 0], t[p, r, 1], t[p, r, 2], t[p, r, 3]
        b[ot + r, 0], b[ot + r, 1], b[ot + r, 2], b[ot + r, 3] = v0, v1, v2, v3


#: the lanes _copy_tables writes out: a TABLES_COPIED_AT other than these would copy some
#: lanes' tables and leave the others' stale, so the module refuses to load.
_COPY_TABLES_LANES = 4
if TABLES_COPIED_AT != _COPY_TABLES_LANES:  # pragma: no cover - an edit of this module
    raise ImportError(f'kernel.TABLES_COPIED_AT is {TABLES_COPIED_AT}, but _copy_tables writes '
                      f'out {_COPY_TABLES_LANES} lanes: change both together')


@jit_inline
def _tab(W, b, ot, t, p, r, m):  # pragma: no cover - compiled
    """Row r of drive phase p's tables for lane m: in place, or b's copy (_tables_copied)."""
    return b[ot + r, m] if _tables_copied(W) else t[p, r, m]


@jit_inline
def _draw3(g, b, r0, L):  # pragma: no cover - compiled
    """Three normals of each lane's generator (words in ``g``) into rows r0 .. r0 + 2 of ``b``."""
    for m in range(L):
        hi, lo, ih, il = g[0, m], g[1, m], g[2, m], g[3, m]
        hi, lo, b[r0, m] = standard_normal(hi, lo, ih, il)
        hi, lo, b[r0 + 1, m] = standard_normal(hi, lo, ih, il)
        hi, lo, b[r0 + 2, m] = standard_normal(hi, lo, ih, il)
        g[0, m] = hi
        g[1, m] = lo


@jit_inline
def _sample_driven(W, nc_t, nl_t, nb_t, nd_t, noise_on, b):  # pragma: no cover - compiled
    """
    One loop sample with the drive loop (drive.enabled): the engine's order, lane by lane.

    plant.measure (both axes), drive.step (force from the NCO phase, I/Q,
    PLL, NCO, AGC), force_balance with f_hat and the demodulator's references
    from the drive's reference of this sample, the coupled plant's step, the
    add-on on the same regressor.  The ideal drive's phase tables are not read.
    """
    nc = len(nc_t)
    nl = len(nl_t)
    nb = len(nb_t)
    nd = len(nd_t)
    cs = N_COEF
    sec_l = cs + 5 * nc
    sec_b = sec_l + 5 * nl
    cd = drive_coefficient_row0(nc, nl, nb)
    sec_d = cd + N_DCOEF
    o = state_row0(nc, nl, nb, nd)
    st_c = o + N_STATE
    st_r = st_c + 2 * nc
    st_q = st_r + 2 * nl
    st_b = st_q + 2 * nl
    sd = o + drive_state_row0(nc, nl, nb)
    st_di = sd + N_DSTATE
    st_dq = st_di + 2 * nd
    ox = input_row0(nc, nl, nb, nd)
    oxd = ox + N_X
    for m in range(W):
        y = b[o + S_Y, m]
        v = b[o + S_V, m]
        x = b[sd + SD_X, m]
        vx = b[sd + SD_VX, m]
        c = b[sd + SD_C, m]
        sn = b[sd + SD_S, m]
        y_si = _measure(y, b[C_Q0, m], noise_on, b[C_SN, m], b[ox + X_N, m])
        x_si = _measure(x, b[C_Q0, m], noise_on, b[cd + DR_SNX, m], b[oxd + XD_NX, m])
        amp_m = _length_si(b[sd + SD_AMP, m], b[cd + DR_Q0, m])
        # drive.step
        fxn = _d_force(b[sd + SD_F, m], c, sn, (b[cd + DR_CA, m], b[cd + DR_SA, m]))
        mi, mq = _d_mix(_c_in(x_si, b[cd + DR_INV_Q0, m]), c, sn)
        il = _filter(b, mi, sec_d, st_di, nd, m)
        ql = _filter(b, mq, sec_d, st_dq, nd, m)
        (b[sd + SD_C, m], b[sd + SD_S, m], b[sd + SD_WI, m], b[sd + SD_FI, m], b[sd + SD_F, m],
         amp, err, w) = _d_update(
            il, ql, c, sn, b[sd + SD_WI, m], b[sd + SD_FI, m], _rows4(b, cd + DR_CD, m),
            _rows2(b, cd + DR_KP, m),
            (b[cd + DR_X, m], b[cd + DR_FFF, m], b[cd + DR_KPA, m], b[cd + DR_KIAH, m],
             b[cd + DR_FMAX, m]), b[cd + DR_EPS2, m])
        b[sd + SD_AMP, m] = amp
        b[sd + SD_ACA, m] += amp
        b[sd + SD_ACF, m] += w
        b[sd + SD_ACE, m] += err
        force_x = _d_force_si(fxn, b[cd + DR_FORCE_UNIT, m])
        # controller.step on the drive's reference
        rc, rs, dc, ds = _d_ref(c, sn, amp_m, b[cd + DR_INV_XM, m], b[cd + DR_FLOOR, m])
        xc = _filter(b, _c_in(y_si, b[C_INV_Q0, m]), cs, st_c, nc, m)
        u, force, uc_si = _c_out(xc, b[o + S_THR, m], b[o + S_THQ, m],
                                 _pv((b[cd + DR_FR_A, m], b[cd + DR_FR_B, m]), rc, rs),
                                 _pv((b[cd + DR_FQ_A, m], b[cd + DR_FQ_B, m]), rc, rs),
                                 b[C_FORCE_UNIT, m])
        xr, xq = _demod_in(u, _pv((b[cd + DR_DR_A, m], b[cd + DR_DR_B, m]), dc, ds),
                           _pv((b[cd + DR_DQ_A, m], b[cd + DR_DQ_B, m]), dc, ds))
        b[o + S_ACR, m] += _filter(b, xr, sec_l, st_r, nl, m)
        b[o + S_ACQ, m] += _filter(b, xq, sec_l, st_q, nl, m)
        # plant.advance: the coupled step
        b[o + S_Y, m], b[o + S_V, m], b[sd + SD_X, m], b[sd + SD_VX, m] = _coupled(
            _rows16(b, cd + DR_PHI0, m), _rows16(b, cd + DR_PHI1, m), _rows8(b, cd + DR_GAM0, m),
            _rows8(b, cd + DR_GAM1, m), _rows10(b, cd + DR_CHOL, m),
            (b[cd + DR_INV_FORCE, m], b[cd + DR_INV_W0, m]), y, v, x, vx, force, force_x,
            b[ox + X_RATE, m], noise_on, b[ox + X_W1, m], b[ox + X_W2, m], b[oxd + XD_W3, m],
            b[oxd + XD_W4, m])
        # add-on.step on the same regressor
        eb = _filter(b, _a_in(uc_si, b[C_INV_FORCE_A, m]), sec_b, st_b, nb, m)
        rh, qh = _law(b[o + S_RH, m], b[o + S_QH, m],
                      _pv((b[cd + DR_LR_A, m], b[cd + DR_LR_B, m]), rc, rs),
                      _pv((b[cd + DR_LQ_A, m], b[cd + DR_LQ_B, m]), rc, rs), eb)
        b[o + S_RH, m] = rh
        b[o + S_QH, m] = qh
        b[o + S_AAR, m] += rh
        b[o + S_AAQ, m] += qh
        b[o + S_BIR, m] += rh
        b[o + S_BIQ, m] += qh


@jit_inline
def _sample(W, nc_t, nl_t, nb_t, adc_t, lim_t, k, drift, period_s, noise_on, b, t, p,
            nt_t=(), meas=0.0):  # pragma: no cover - compiled
    """
    One loop sample of lanes 0..W-1, in the engine's order, on the lane buffer ``b``.

    ``b`` holds, one column per lane, the coefficients (rows from 0), the
    state (from :func:`state_row0`), this sample's inputs (from
    :func:`input_row0`) and this drive phase's tables (from
    :func:`table_row0`; one lane reads drive phase ``p``'s row of ``t`` in
    place, :func:`_tab`), all at compile-time offsets.  A function of its own,
    so that none of its values outlive the lane loop.  The add-on's
    arithmetic runs even with the add-on off, on zero coefficients: it
    reaches nothing (its compensations are never applied), and a lane loop
    without branches vectorises.  The ADC and the actuator's saturation are
    switched by the lengths of ``adc_t`` and ``lim_t``: off, their code is not
    compiled at all; so is the mode tuner's band-pass and power (``nt_t``,
    ``meas`` = 1.0 in a half-period's measuring part, else 0.0).
    """
    nc = len(nc_t)
    nl = len(nl_t)
    nb = len(nb_t)
    nt = len(nt_t)
    cs = N_COEF                   # sections: compensator, low-pass, band-pass
    sec_l = cs + 5 * nc
    sec_b = sec_l + 5 * nl
    o = state_row0(nc, nl, nb, 0, nt)    # state, then the filters' states
    st_c = o + N_STATE
    st_r = st_c + 2 * nc
    st_q = st_r + 2 * nl
    st_b = st_q + 2 * nl
    ox = input_row0(nc, nl, nb, 0, nt)
    ot = table_row0(nc, nl, nb, 0, nt)
    tc = tuner_coefficient_row0(nc, nl, nb)
    sec_t = tc + N_TCOEF
    ts = o + tuner_state_row0(nc, nl, nb)
    st_t = ts + N_TSTATE
    for m in range(W):
        y = b[o + S_Y, m]
        v = b[o + S_V, m]
        y_si = _measure(y, b[C_Q0, m], noise_on, b[C_SN, m], b[ox + X_N, m])
        if len(adc_t) > 0:
            y_si = _adc(y_si, b[C_ADC_INV, m], b[C_ADC_LSB, m], b[C_ADC_MIN, m], b[C_ADC_MAX, m])
        # controller.step: compensator, u = u_C - f_hat, demodulator
        xc = _filter(b, _c_in(y_si, b[C_INV_Q0, m]), cs, st_c, nc, m)
        u, force, uc_si = _c_out(xc, b[o + S_THR, m], b[o + S_THQ, m],
                                 _tab(W, b, ot, t, p, T_FR, m), _tab(W, b, ot, t, p, T_FQ, m),
                                 b[C_FORCE_UNIT, m])
        if len(lim_t) > 0:
            u, force = _flim(u, b[C_UMAX, m], b[C_FORCE_UNIT, m])
        xr, xq = _demod_in(u, _tab(W, b, ot, t, p, T_DR, m), _tab(W, b, ot, t, p, T_DQ, m))
        b[o + S_ACR, m] += _filter(b, xr, sec_l, st_r, nl, m)
        b[o + S_ACQ, m] += _filter(b, xq, sec_l, st_q, nl, m)
        # plant.advance (SensePlant.advance drifts w_xy only with a drift, so does this)
        w_xy = b[C_WXY, m] if drift == 0.0 else _drift(b[C_WXY, m], drift, k, period_s)
        b[o + S_Y, m], b[o + S_V, m] = _advance(
            (b[C_A11, m], b[C_A12, m], b[C_A21, m], b[C_A22, m], b[C_B1, m], b[C_B2, m]),
            (b[C_L11, m], b[C_L21, m], b[C_L22, m]),
            (b[C_INV_FORCE_P, m], b[C_INV_W0_P, m], b[C_DXY, m], b[C_X, m]),
            w_xy, y, v, force, b[ox + X_RATE, m],
            (_tab(W, b, ot, t, p, T_FC0, m), _tab(W, b, ot, t, p, T_FC1, m)),
            (_tab(W, b, ot, t, p, T_FS0, m), _tab(W, b, ot, t, p, T_FS1, m)),
            noise_on, b[ox + X_W1, m], b[ox + X_W2, m])
        # add-on.step
        eb = _filter(b, _a_in(uc_si, b[C_INV_FORCE_A, m]), sec_b, st_b, nb, m)
        rh, qh = _law(b[o + S_RH, m], b[o + S_QH, m], _tab(W, b, ot, t, p, T_LR, m),
                      _tab(W, b, ot, t, p, T_LQ, m), eb)
        b[o + S_RH, m] = rh
        b[o + S_QH, m] = qh
        b[o + S_AAR, m] += rh
        b[o + S_AAQ, m] += qh
        b[o + S_BIR, m] += rh
        b[o + S_BIQ, m] += qh
        if nt:
            # tuner.step: its own band-pass on u_C and the half-period's power
            et = _filter(b, _a_in(uc_si, b[tc + TC_INV_FORCE, m]), sec_t, st_t, nt, m)
            b[ts + TS_ACC, m] = _t_power(b[ts + TS_ACC, m], et, meas)


@jit_inline
def _rebuild_tables(t, dev, phase_cs, n_phase, m0, L):  # pragma: no cover - compiled
    """SensePlant._rebuild_tables for lanes 0..L-1 of this call's tables ``t``."""
    for m in range(L):
        q = m0 + m
        amp, cphi, sphi = _car_state(dev[D_AMP_T, q], dev[D_PHI, q], dev[D_ALPHA, q])
        k0, k1, k2, k3 = dev[D_K0, q], dev[D_K1, q], dev[D_K2, q], dev[D_K3, q]
        k4, k5, k6, k7 = dev[D_K4, q], dev[D_K5, q], dev[D_K6, q], dev[D_K7, q]
        for ph in range(n_phase):
            c, s = _car_phase(phase_cs[0, ph], phase_cs[1, ph], amp, cphi, sphi)
            t[ph, T_FC0, m], t[ph, T_FC1, m] = _fresp(k0, k1, k2, k3, c, s)
            t[ph, T_FS0, m], t[ph, T_FS1, m] = _fresp(k4, k5, k6, k7, c, s)


@jit_kernel
def advance_lanes(lanes_t, nc_t, nl_t, nb_t, nd_t, k0, nk, m0, m1, n_phase, block, stale,
                  addon_on, noise_t, drift, period_s, r_a, r_b, sched, cf, tab, st, rng, rng_d,
                  ring, rates, rate_per_lane, out_a, out_b, adc_t, lim_t, nf_t, upd_every,
                  carrier_on, deg_k,
                  deg_d, temps, temp_per_lane, dev, rng_c,
                  phase_cs, nt_t, t_window, t_settle, t_stale, out_c,
                  n_out_c, trace_every, out_t):  # pragma: no cover - compiled
    """
    Advance lanes m0..m1-1 over samples k0..k0+nk-1; returns (outputs A, B, traces) made.

    lanes_t, nc_t, nl_t, nb_t, nd_t: tuples whose lengths are the lane width W
    (at least m1 - m0) and the section counts of the compensator, of each
    demodulator low-pass, of the band-pass and of the drive's I/Q low-pass, 0
    without the drive loop (a tuple's length is part of its type, so each
    count is a compile-time constant, the section loops unroll and a drive
    loop that is off compiles to nothing); ``noise_t``'s length (0 or 1)
    switches the noise, so that the measurement's ``y + noise`` is no select
    on the loop's critical chain; ``rng_d`` holds the drive noise
    streams' words (read only with the drive loop).  ``cf`` (:func:`coefficient_rows` rows),
    ``tab`` and ``st`` (:func:`state_rows` rows) hold every lane's
    coefficients, tables and state, ``rng`` its generator's four words,
    ``ring`` the compensations not yet applied.  ``sched`` is the schedule at
    k0 and is updated to k0 + nk; ``rates`` has shape (nk, M) with
    ``rate_per_lane``, else (nk, 1), one rate for all.  Outputs are written
    to ``out_a[j, row, m]`` / ``out_b[j, row, m]`` for the j-th interval
    closed in this call (rows A_* and B_*).

    The device (issue 10): ``adc_t``, ``lim_t`` switch the ADC and the
    actuator's saturation at compile time (their lengths), ``nf_t``'s length
    is the 1/f generator's section count.  Every ``upd_every`` samples from
    sample 0 (0: never) the plant is perturbed at the temperature
    ``temps[u, m]`` (``temp_per_lane``, else ``temps[u, 0]``) of the call's
    u-th update instant, from the polynomials of degrees (deg_k, deg_d) in
    ``dev`` (:mod:`mems_gyro_core.kernel_device`); with ``carrier_on``, each
    drive cycle draws the carrier's noise from ``rng_c``; either rebuilds the
    forcing tables from the phase tables ``phase_cs`` (cos, sin).  The
    perturbed coefficients and tables are written back to ``cf`` and ``tab``.

    The mode tuner (issue 11): ``nt_t``'s length is its band-pass's section
    count (0: off, compiled out); half-periods of ``t_window`` samples, of
    which the first ``t_settle`` are not measured; a command applies
    ``t_stale`` samples after its half-period, as an extra perturbation
    update; each application is written to ``out_c[j, row, m]`` (rows O_*)
    and ``n_out_c[0]`` counts them.

    Traces (``engine.run``'s): with ``trace_every`` > 0 the raw rate and
    quadrature estimates of each sample k with k % trace_every == 0 go to
    ``out_t[i, 0|1, m]``; the third number returned counts them.
    """
    W = len(lanes_t)
    noise_on = len(noise_t) > 0
    L = m1 - m0
    if L > W or L < 1:
        raise ValueError('advance_lanes: 1 to W lanes per call')
    nc = len(nc_t)
    nl = len(nl_t)
    nb = len(nb_t)
    nd = len(nd_t)
    nt = len(nt_t)
    ncf = coefficient_rows(nc, nl, nb, nd, nt)
    nst = state_rows(nc, nl, nb, nd, nt)
    o = state_row0(nc, nl, nb, nd, nt)
    ox = input_row0(nc, nl, nb, nd, nt)
    ot = table_row0(nc, nl, nb, nd, nt)
    tc = tuner_coefficient_row0(nc, nl, nb, nd)
    ts = o + tuner_state_row0(nc, nl, nb, nd)
    nco = 0
    sd = o + drive_state_row0(nc, nl, nb)
    cdr = drive_coefficient_row0(nc, nl, nb)
    # the lanes' coefficients, state, inputs and (_tables_copied) this drive phase's tables in
    # one buffer of the kernel's own, at compile-time offsets (idle lanes stay zero). numba's
    # np.zeros is a call whose result LLVM cannot see into, so without the test below the row
    # stride (shape[1]) is unknown, every two rows might overlap, and the lane loop is left
    # scalar ("runtime pointer checks needed", "too many memory checks"); past the test the
    # stride is W, a constant, the compiler sees every distance between two elements of b,
    # and the lane loop vectorises
    b = np.zeros((ot + N_TAB, W))
    if b.shape[1] != W:
        raise ValueError('advance_lanes: lane buffer width')
    g = np.zeros((4, W), dtype=np.uint64)
    gd = np.zeros((4, W), dtype=np.uint64)
    for m in range(L):
        q = m0 + m
        for r in range(ncf):
            b[r, m] = cf[r, q]
        for r in range(nst):
            b[o + r, m] = st[r, q]
        for r in range(4):
            g[r, m] = rng[r, q]
            if nd:
                gd[r, m] = rng_d[r, q]
    # this call's tables, lanes contiguous by phase
    t = np.zeros((n_phase, N_TAB, W))
    if t.shape[1] != N_TAB or t.shape[2] != W:    # constant strides, as b's above
        raise ValueError('advance_lanes: drive phase table width')
    for m in range(L):
        for r in range(N_TAB):
            for ph in range(n_phase):
                t[ph, r, m] = tab[r, ph, m0 + m]
    # the schedule
    p = sched[K_P]
    bc = sched[K_BC]
    bi = sched[K_BI]
    ja = sched[K_JA]
    ca = sched[K_CA]
    la = sched[K_LA]
    jb = sched[K_JB]
    cb = sched[K_CB]
    lb = sched[K_LB]
    first_due = (1 + stale) * block
    nring = stale + 1
    na = 0
    nbo = 0
    ntr = 0
    nterm = (deg_k + 1) * (deg_d + 1)
    iu = 0
    for i in range(nk):
        k = k0 + i
        # -- the compensation due at this sample (controller.step)
        if addon_on and bc == 0 and k >= first_due:
            slot = (bi - (1 + stale)) % nring
            for m in range(L):
                b[o + S_THR, m], b[o + S_THQ, m] = _theta(
                    ring[slot, 0, m0 + m], ring[slot, 1, m0 + m], b[C_INV_W0_C, m], b[C_W0_C, m])
        # -- this sample's noise draws (plant.measure) and rates
        if noise_on:
            _draw3(g, b, ox + X_N, L)             # n, w1, w2
            if nd:
                _draw3(gd, b, ox + N_X + XD_NX, L)  # the drive's stream: n_x, w3, w4
        if rate_per_lane:
            for m in range(L):
                b[ox + X_RATE, m] = rates[i, m0 + m]
        else:
            r0 = rates[i, 0]
            for m in range(L):
                b[ox + X_RATE, m] = r0
        # -- the plant's perturbation update and drive cycle (SensePlant.advance, issue 10)
        update = upd_every > 0 and k % upd_every == 0
        cycle = carrier_on and p == 0
        # the tuning command due at this sample (SensePlant.advance: an extra update instant)
        tune = nt > 0 and k >= t_window + t_stale and (k - t_stale) % t_window == 0
        if tune:
            for m in range(L):
                b[ts + TS_DK, m] = _t_delta(b[ts + TS_PV, m], (
                    b[tc + TC_W2B, m], b[tc + TC_KAPPA, m], b[tc + TC_PVB2, m],
                    b[tc + TC_PVMIN, m], b[tc + TC_PVMAX, m]))
        if update or tune:
            for m in range(L):
                q = m0 + m
                (b[C_A11, m], b[C_A12, m], b[C_A21, m], b[C_A22, m], b[C_B1, m], b[C_B2, m],
                 b[C_L11, m], b[C_L21, m], b[C_L22, m], b[C_WXY, m],
                 b[C_DXY, m], dk) = perturbed_lane(
                     dev, q, temps[iu, q if temp_per_lane else 0], deg_k, deg_d,
                     b[ts + TS_DK, m] if nt else 0.0)
                if tune:
                    out_c[nco, O_VOLT, q] = b[ts + TS_PV, m]
                    out_c[nco, O_SHIFT, q] = b[ts + TS_PSHIFT, m]
                    out_c[nco, O_POWER, q] = b[ts + TS_PPOWER, m]
                    out_c[nco, O_MISMATCH, q] = _t_mis(dev[D_WY, q] * dev[D_WY, q], dk)
            if tune:
                nco += 1
            iu += 1
            update = True
        if cycle:
            for m in range(L):
                carrier_lane(nf_t, dev, rng_c, m0 + m, nterm)
        if update or cycle:
            _rebuild_tables(t, dev, phase_cs, n_phase, m0, L)
        # -- the sample, lane by lane
        if nd:
            _sample_driven(W, nc_t, nl_t, nb_t, nd_t, noise_on, b)
        else:
            if _tables_copied(W):     # else the lane loop reads them in place (_tab)
                _copy_tables(b, ot, t, p)
            _sample(W, nc_t, nl_t, nb_t, adc_t, lim_t, k, drift, period_s, noise_on, b, t, p,
                    nt_t, 1.0 if nt and k % t_window >= t_settle else 0.0)
        # -- output intervals closing at this sample (OutputDecimator.push)
        ca += 1
        if ca == la:
            for m in range(L):
                q = m0 + m
                out_a[na, A_CONV_R, q], out_a[na, A_CONV_Q, q] = _si(
                    _mean(b[o + S_ACR, m], ca), _mean(b[o + S_ACQ, m], ca), b[C_W0_D, m],
                    b[C_HALF_W0_D, m])
                b[o + S_ACR, m] = 0.0
                b[o + S_ACQ, m] = 0.0
                if addon_on:
                    out_a[na, A_RATE, q], out_a[na, A_QUAD, q] = _si(
                        _mean(b[o + S_AAR, m], ca), _mean(b[o + S_AAQ, m], ca), b[C_W0_A, m],
                        b[C_HALF_W0_A, m])
                b[o + S_AAR, m] = 0.0
                b[o + S_AAQ, m] = 0.0
                if nd:
                    out_a[na, A_DAMP, q], out_a[na, A_DFREQ, q], out_a[na, A_DERR, q] = _d_si(
                        _mean(b[sd + SD_ACA, m], ca), _mean(b[sd + SD_ACF, m], ca),
                        _mean(b[sd + SD_ACE, m], ca), b[cdr + DR_Q0, m], b[cdr + DR_HZ, m])
                    b[sd + SD_ACA, m] = 0.0
                    b[sd + SD_ACF, m] = 0.0
                    b[sd + SD_ACE, m] = 0.0
            na += 1
            ja += 1
            la = _end(ja + 1, r_a) - _end(ja, r_a)
            ca = 0
        cb += 1
        if cb == lb:
            for m in range(L):
                q = m0 + m
                if addon_on:
                    out_b[nbo, B_RATE, q], out_b[nbo, B_QUAD, q] = _si(
                        _mean(b[o + S_BIR, m], cb), _mean(b[o + S_BIQ, m], cb), b[C_W0_A, m],
                        b[C_HALF_W0_A, m])
                b[o + S_BIR, m] = 0.0
                b[o + S_BIQ, m] = 0.0
            nbo += 1
            jb += 1
            lb = _end(jb + 1, r_b) - _end(jb, r_b)
            cb = 0
        # -- the raw estimates every trace_every samples (engine.run's trace; 0: none)
        if trace_every > 0 and k % trace_every == 0:
            for m in range(L):
                out_t[ntr, 0, m0 + m] = b[o + S_RH, m]
                out_t[ntr, 1, m0 + m] = b[o + S_QH, m]
            ntr += 1
        # -- the tuner's half-period ending at this sample (tuner.step): the next command
        if nt and (k + 1) % t_window == 0:
            half = (k + 1) // t_window
            count = t_window - t_settle
            for m in range(L):
                power = _mean(b[ts + TS_ACC, m], count)
                b[ts + TS_ACC, m] = 0.0
                if half % 2 == 0:
                    b[ts + TS_JPLUS, m] = power
                    sign = -1.0
                else:
                    if half > 1:
                        (b[ts + TS_CENTER, m], b[ts + TS_BOOST, m], b[ts + TS_RUN, m],
                         b[ts + TS_SIGN, m]) = _t_update(
                            b[ts + TS_CENTER, m], b[ts + TS_BOOST, m], b[ts + TS_RUN, m],
                            b[ts + TS_SIGN, m], b[ts + TS_JPLUS, m], power, b[tc + TC_GAIN, m],
                            b[tc + TC_MAXSTEP, m], b[tc + TC_MAXBOOST, m])
                    sign = 1.0
                shift = b[ts + TS_CENTER, m] + sign * b[tc + TC_DITHER, m]
                b[ts + TS_PSHIFT, m] = shift
                b[ts + TS_PV, m] = _t_volt(shift, (b[tc + TC_VB2, m], b[tc + TC_INVK, m],
                                                   b[tc + TC_VMIN, m], b[tc + TC_VMAX, m]))
                b[ts + TS_PPOWER, m] = power * b[tc + TC_PUNIT, m]
        # -- the block's compensation (add-on.step at a block end)
        if addon_on and bc == block - 1:
            slot = bi % nring
            for m in range(L):
                q = m0 + m
                ring[slot, 0, q], ring[slot, 1, q] = _si(b[o + S_RH, m], b[o + S_QH, m],
                                                         b[C_W0_A, m], b[C_HALF_W0_A, m])
        # -- next sample
        p += 1
        if p == n_phase:
            p = 0
        bc += 1
        if bc == block:
            bc = 0
            bi += 1
    for m in range(L):
        q = m0 + m
        for r in range(nst):
            st[r, q] = b[o + r, m]
        rng[0, q] = g[0, m]
        rng[1, q] = g[1, m]
        if nd:
            rng_d[0, q] = gd[0, m]
            rng_d[1, q] = gd[1, m]
        if upd_every > 0:     # the perturbed plant and its tables persist into the next call
            for r in range(N_COEF):
                cf[r, q] = b[r, m]
        if upd_every > 0 or carrier_on:
            for r in (T_FC0, T_FC1, T_FS0, T_FS1):
                for ph in range(n_phase):
                    tab[r, ph, q] = t[ph, r, m]
    sched[K_P] = p
    sched[K_BC] = bc
    sched[K_BI] = bi
    sched[K_JA] = ja
    sched[K_CA] = ca
    sched[K_LA] = la
    sched[K_JB] = jb
    sched[K_CB] = cb
    sched[K_LB] = lb
    n_out_c[0] = nco
    return na, nbo, ntr
