"""The reference engine's schedule as one numba-compiled kernel (single gyro and ensemble).

The plain engine (:mod:`mems_gyro_core.engine` with the step objects of
:mod:`mems_gyro_core.blocks`) is the specification; this kernel runs the same
schedule, sample by sample, with the same floating-point operations in the
same order: the rate held from the scenario samples by stamp, the plant's
measurement and exact ZOH step, the compensator, ``u = u_C - f_hat``, the
conventional demodulator, the add-on's band-pass and adaptation law, its
compensation applied ``staleness_blocks`` blocks late, and the boxcar output
decimation.  Every coefficient and table is read from the step objects
themselves (``SensePlant(d)._a11`` ...), so the kernel cannot disagree with
them about a constant, and the noise is the same stream: each member's
``numpy.random.Generator(PCG64(seed))`` draws, in order, the normals
:class:`blocks.NoiseSource` draws (numba's port of numpy's ziggurat on the
same bit generator: the same numbers, held equal by a test), and passes
them in.

Exactness: compiled without fastmath, so LLVM neither reassociates nor fuses
``a * b + c`` into an FMA (it contracts only under the ``contract`` flag; the
tests would see a single fused multiply-add), with ``error_model='numpy'``
(no division-by-zero branches; the only divisor is w0 > 0).  Integer
schedule arithmetic (``k % N``, block and output counters) is exact either
way.  So its streams equal the plain engine's bit for bit
(``test_fast_engine.py``, ``test_ensemble.py``).

One kernel serves both uses: ``run`` is a one-member ensemble.  Members are
independent, so the kernel steps members outer, samples inner within a chunk
of samples (the state and each filter's first section in registers), and all
members finish a chunk before the next one starts; ``run_ensemble`` splits
the members over threads (the kernel and the normal generation are
``nogil``).
"""

from __future__ import annotations

import os
import threading
import time
from typing import Dict, List, Optional, Sequence

import numpy as np

from .blocks import NOISE_CHUNK_SAMPLES, AdaptiveAddon, ForceBalanceController, InputError, ProtocolError, SensePlant
from .design import LoopDesign, build_design
from .engine import STREAM_NAMES, RunResult, Stream
from .scenario import ScenarioSampler

try:  # numba is pinned in requirements.txt; without it run() falls back to the plain engine
    from numba import njit
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

    def njit(*args, **kwargs):
        def wrap(f):
            return f
        return wrap

# per-member scalar coefficients (cf[m, i])
(C_SN, C_Q0, C_INV_Q0, C_FSCALE, C_INV_FORCE_P, C_INV_W0_P, C_X, C_WXY, C_DXY,
 C_A11, C_A12, C_A21, C_A22, C_B1, C_B2, C_L11, C_L21, C_L22,
 C_INV_W0_C, C_OMEGA0_C, C_W0_D, C_HALF_W0_D, C_DINV_D,
 C_INV_FORCE_A, C_W0_A, C_HALF_W0_A, C_DINV_A, N_COEF) = range(28)
# per-member tables by drive phase (tab[m, i, p])
(T_FC0, T_FC1, T_FS0, T_FS1, T_FR, T_FQ, T_DR, T_DQ, T_LAWR, T_LAWQ, N_TAB) = range(11)
# per-member state (st[m, i])
(S_Y, S_V, S_THR, S_THQ, S_RH, S_QH, S_ACR, S_ACQ, S_AAR, S_AAQ, N_STATE) = range(11)
# output rows (out[m, i, j])
O_CONV_R, O_CONV_Q, O_RATE, O_QUAD = range(4)

SUPER_CHUNKS = 16  # noise chunks per kernel call of a single gyro


@njit(cache=True, nogil=True, error_model='numpy')
def _kernel(k0, nk, N, D, block, stale, addon_on, noise_on, drift, period_s, m0, m1,
            rates, noise, cf, tab, sc, sb, slr, slq, st, zc, zb, zlr, zlq, ring, out):  # pragma: no cover - compiled
    nc = sc.shape[1]
    nb = sb.shape[1]
    nl = slr.shape[1]
    first_due = (1 + stale) * block
    nring = stale + 1
    for m in range(m0, m1):
        g = m - m0
        sn = cf[m, C_SN]
        q0 = cf[m, C_Q0]
        inv_q0 = cf[m, C_INV_Q0]
        fscale = cf[m, C_FSCALE]
        inv_force_p = cf[m, C_INV_FORCE_P]
        inv_w0_p = cf[m, C_INV_W0_P]
        X = cf[m, C_X]
        wxy0 = cf[m, C_WXY]
        dxy = cf[m, C_DXY]
        a11 = cf[m, C_A11]
        a12 = cf[m, C_A12]
        a21 = cf[m, C_A21]
        a22 = cf[m, C_A22]
        b1 = cf[m, C_B1]
        b2 = cf[m, C_B2]
        l11 = cf[m, C_L11]
        l21 = cf[m, C_L21]
        l22 = cf[m, C_L22]
        inv_w0_c = cf[m, C_INV_W0_C]
        omega0_c = cf[m, C_OMEGA0_C]
        w0_d = cf[m, C_W0_D]
        half_w0_d = cf[m, C_HALF_W0_D]
        dinv_d = cf[m, C_DINV_D]
        inv_force_a = cf[m, C_INV_FORCE_A]
        w0_a = cf[m, C_W0_A]
        half_w0_a = cf[m, C_HALF_W0_A]
        dinv_a = cf[m, C_DINV_A]
        y = st[m, S_Y]
        v = st[m, S_V]
        th_r = st[m, S_THR]
        th_q = st[m, S_THQ]
        rh = st[m, S_RH]
        qh = st[m, S_QH]
        acr = st[m, S_ACR]
        acq = st[m, S_ACQ]
        aar = st[m, S_AAR]
        aaq = st[m, S_AAQ]
        w1 = 0.0
        w2 = 0.0
        # the first section of each filter in registers (R1's filters have one section each)
        c0, c1, c2, c3, c4 = sc[m, 0, 0], sc[m, 0, 1], sc[m, 0, 2], sc[m, 0, 3], sc[m, 0, 4]
        zc0, zc1 = zc[m, 0, 0], zc[m, 0, 1]
        r0, r1, r2, r3, r4 = slr[m, 0, 0], slr[m, 0, 1], slr[m, 0, 2], slr[m, 0, 3], slr[m, 0, 4]
        zr0, zr1 = zlr[m, 0, 0], zlr[m, 0, 1]
        q0_, q1_, q2_, q3_, q4_ = slq[m, 0, 0], slq[m, 0, 1], slq[m, 0, 2], slq[m, 0, 3], slq[m, 0, 4]
        zq0, zq1 = zlq[m, 0, 0], zlq[m, 0, 1]
        e0, e1, e2, e3, e4 = sb[m, 0, 0], sb[m, 0, 1], sb[m, 0, 2], sb[m, 0, 3], sb[m, 0, 4]
        zb0, zb1 = zb[m, 0, 0], zb[m, 0, 1]
        # the schedule as counters (an integer division per sample costs more than the arithmetic)
        p = k0 % N                      # drive phase k % N
        oc = k0 % D                     # position in the output interval
        jo = k0 // D                    # output index of the interval
        bc = k0 % block                 # position in the compensation block
        bi = k0 // block                # block index
        for i in range(nk):
            k = k0 + i
            rate = rates[i]
            # -- plant.measure()
            if noise_on:
                nn = noise[g, 3 * i]
                w1 = noise[g, 3 * i + 1]
                w2 = noise[g, 3 * i + 2]
                ym = y + sn * nn
            else:
                ym = y
            y_si = ym * q0
            # -- controller.step(): compensation due at this sample
            if addon_on and bc == 0 and k >= first_due:
                slot = (bi - (1 + stale)) % nring
                th_r = ring[m, slot, 0] * inv_w0_c
                th_q = 2.0 * ring[m, slot, 1] / omega0_c
            x = y_si * inv_q0
            yy = c0 * x + zc0
            zc0 = c1 * x - c3 * yy + zc1
            zc1 = c2 * x - c4 * yy
            x = yy
            for s in range(1, nc):
                yy = sc[m, s, 0] * x + zc[m, s, 0]
                zc[m, s, 0] = sc[m, s, 1] * x - sc[m, s, 3] * yy + zc[m, s, 1]
                zc[m, s, 1] = sc[m, s, 2] * x - sc[m, s, 4] * yy
                x = yy
            u_c = -x
            u = u_c - (th_r * tab[m, T_FR, p] + th_q * tab[m, T_FQ, p])
            # -- conventional demodulator
            x = u * tab[m, T_DR, p]
            yy = r0 * x + zr0
            zr0 = r1 * x - r3 * yy + zr1
            zr1 = r2 * x - r4 * yy
            x = yy
            for s in range(1, nl):
                yy = slr[m, s, 0] * x + zlr[m, s, 0]
                zlr[m, s, 0] = slr[m, s, 1] * x - slr[m, s, 3] * yy + zlr[m, s, 1]
                zlr[m, s, 1] = slr[m, s, 2] * x - slr[m, s, 4] * yy
                x = yy
            r = x
            x = u * tab[m, T_DQ, p]
            yy = q0_ * x + zq0
            zq0 = q1_ * x - q3_ * yy + zq1
            zq1 = q2_ * x - q4_ * yy
            x = yy
            for s in range(1, nl):
                yy = slq[m, s, 0] * x + zlq[m, s, 0]
                zlq[m, s, 0] = slq[m, s, 1] * x - slq[m, s, 3] * yy + zlq[m, s, 1]
                zlq[m, s, 1] = slq[m, s, 2] * x - slq[m, s, 4] * yy
                x = yy
            q = x
            acr += r
            acq += q
            out_now = oc == D - 1
            j = jo
            if out_now:
                out[m, O_CONV_R, j] = acr * dinv_d * w0_d
                out[m, O_CONV_Q, j] = acq * dinv_d * half_w0_d
                acr = 0.0
                acq = 0.0
            force = u * fscale
            uc_si = u_c * fscale
            # -- plant.advance(force, rate)
            uu = force * inv_force_p
            ac = -(2.0 * rate * inv_w0_p + dxy) * X
            wxy = wxy0
            if drift != 0.0:
                wxy = wxy * (1.0 + drift * k * period_s)
            as_ = -wxy * X
            ny = (a11 * y + a12 * v + b1 * uu + ac * tab[m, T_FC0, p] + as_ * tab[m, T_FS0, p])
            nv = (a21 * y + a22 * v + b2 * uu + ac * tab[m, T_FC1, p] + as_ * tab[m, T_FS1, p])
            if noise_on:
                ny += l11 * w1
                nv += l21 * w1 + l22 * w2
            y = ny
            v = nv
            # -- add-on
            if addon_on:
                x = uc_si * inv_force_a
                yy = e0 * x + zb0
                zb0 = e1 * x - e3 * yy + zb1
                zb1 = e2 * x - e4 * yy
                x = yy
                for s in range(1, nb):
                    yy = sb[m, s, 0] * x + zb[m, s, 0]
                    zb[m, s, 0] = sb[m, s, 1] * x - sb[m, s, 3] * yy + zb[m, s, 1]
                    zb[m, s, 1] = sb[m, s, 2] * x - sb[m, s, 4] * yy
                    x = yy
                eb = x
                rh = rh + tab[m, T_LAWR, p] * eb
                qh = qh + tab[m, T_LAWQ, p] * eb
                aar += rh
                aaq += qh
                if out_now:
                    out[m, O_RATE, j] = aar * dinv_a * w0_a
                    out[m, O_QUAD, j] = aaq * dinv_a * half_w0_a
                    aar = 0.0
                    aaq = 0.0
                if bc == block - 1:
                    slot = bi % nring
                    ring[m, slot, 0] = rh * w0_a
                    ring[m, slot, 1] = qh * half_w0_a
            # -- next sample
            p += 1
            if p == N:
                p = 0
            oc += 1
            if oc == D:
                oc = 0
                jo += 1
            bc += 1
            if bc == block:
                bc = 0
                bi += 1
        zc[m, 0, 0], zc[m, 0, 1] = zc0, zc1
        zlr[m, 0, 0], zlr[m, 0, 1] = zr0, zr1
        zlq[m, 0, 0], zlq[m, 0, 1] = zq0, zq1
        zb[m, 0, 0], zb[m, 0, 1] = zb0, zb1
        st[m, S_Y] = y
        st[m, S_V] = v
        st[m, S_THR] = th_r
        st[m, S_THQ] = th_q
        st[m, S_RH] = rh
        st[m, S_QH] = qh
        st[m, S_ACR] = acr
        st[m, S_ACQ] = acq
        st[m, S_AAR] = aar
        st[m, S_AAQ] = aaq


@njit(cache=True, nogil=True)
def _fill_normals_compiled(rng, out):  # pragma: no cover - compiled
    for i in range(out.shape[0]):
        out[i] = rng.standard_normal()


def fill_normals(rng: np.random.Generator, out: np.ndarray) -> None:
    """``rng.standard_normal(out=out)``: the same numbers from the same generator state.

    numba's Generator.standard_normal is a port of numpy's ziggurat that draws
    from the same bit generator, and costs about half as much per normal
    here; ``test_fast_engine.test_compiled_normals_equal_numpy`` holds it to
    numpy's stream.  ``MEMS_GYRO_NUMPY_NORMALS=1`` uses numpy's own.
    """
    if USE_COMPILED_NORMALS:
        _fill_normals_compiled(rng, out)
    else:
        rng.standard_normal(out=out)


USE_COMPILED_NORMALS = HAVE_NUMBA and os.environ.get('MEMS_GYRO_NUMPY_NORMALS', '') in ('', '0')


@njit(cache=True, nogil=True, error_model='numpy')
def _hold(k0, period_ns, stamps, values, out):  # pragma: no cover - compiled
    """RateHold: out[i] = the value of the last scenario sample stamped at or before stamp(k0 + i).

    stamp(k) = rint(k * period_ns) (round half to even, like Python's round and numpy's rint);
    ``stamps`` starts at or before stamp(k0) and ends after the last stamp.
    """
    j = 0
    for i in range(out.shape[0]):
        ts = np.int64(np.rint((k0 + i) * period_ns))
        while stamps[j + 1] <= ts:
            j += 1
        out[i] = values[j]


@njit(cache=True, nogil=True, error_model='numpy')
def _decimate(k0, values, D, dinv, acc, out):  # pragma: no cover - compiled
    """OutputDecimator.push over ``values`` (samples k0..): acc[0] carries the running sum."""
    a = acc[0]
    for i in range(values.shape[0]):
        k = k0 + i
        a += values[i]
        if (k + 1) % D == 0:
            out[(k + 1) // D - 1] = a * dinv
            a = 0.0
    acc[0] = a


# ---------------------------------------------------------------------------
# from step objects to kernel arrays
# ---------------------------------------------------------------------------
def _sections(f) -> np.ndarray:
    return np.array([[float(c) for c in s] for s in f.sections], dtype=np.float64).reshape(-1, 5)


def _filter_state(f) -> np.ndarray:
    return np.array([[float(a), float(b)] for a, b in f.state], dtype=np.float64).reshape(-1, 2)


def member_arrays(d: LoopDesign) -> Dict[str, np.ndarray]:
    """The kernel's coefficients, tables and initial state of one gyro, read off its step objects."""
    plant = SensePlant(d)
    ctrl = ForceBalanceController(d)
    addon = AdaptiveAddon(d) if d.cfg.addon.enabled else None
    dm = ctrl.demodulator
    cf = np.zeros(N_COEF)
    cf[C_SN] = plant._sn
    cf[C_Q0] = plant._q0
    cf[C_INV_Q0] = ctrl._inv_q0
    cf[C_FSCALE] = ctrl._fscale
    cf[C_INV_FORCE_P] = plant._inv_force
    cf[C_INV_W0_P] = plant._inv_w0
    cf[C_X] = plant._X
    cf[C_WXY] = plant._wxy
    cf[C_DXY] = plant._dxy
    cf[C_A11], cf[C_A12], cf[C_A21], cf[C_A22] = plant._a11, plant._a12, plant._a21, plant._a22
    cf[C_B1], cf[C_B2] = plant._b1, plant._b2
    cf[C_L11], cf[C_L21], cf[C_L22] = plant._l11, plant._l21, plant._l22
    cf[C_INV_W0_C] = ctrl._inv_w0
    cf[C_OMEGA0_C] = ctrl._scales.omega0_rad_s
    cf[C_W0_D] = dm._w0
    cf[C_HALF_W0_D] = dm._half_w0
    cf[C_DINV_D] = dm._out_r._inv
    if dm._out_q._inv != dm._out_r._inv:  # pragma: no cover - one decimation per gyro
        raise ValueError('demodulator decimators differ')
    n = d.samples_per_cycle
    tab = np.zeros((N_TAB, n))
    tab[T_FC0] = [plant._fc[p][0] for p in range(n)]
    tab[T_FC1] = [plant._fc[p][1] for p in range(n)]
    tab[T_FS0] = [plant._fs[p][0] for p in range(n)]
    tab[T_FS1] = [plant._fs[p][1] for p in range(n)]
    tab[T_FR] = ctrl._fr
    tab[T_FQ] = ctrl._fq
    tab[T_DR] = dm._dr
    tab[T_DQ] = dm._dq
    st = np.zeros(N_STATE)
    st[S_Y], st[S_V] = plant.y, plant.v
    st[S_THR], st[S_THQ] = ctrl.theta_rate, ctrl.theta_quad
    st[S_ACR], st[S_ACQ] = dm._out_r._acc, dm._out_q._acc
    if addon is not None:
        cf[C_INV_FORCE_A] = addon._inv_force
        cf[C_W0_A] = addon._w0
        cf[C_HALF_W0_A] = addon._half_w0
        cf[C_DINV_A] = addon._out_r._inv
        tab[T_LAWR] = addon._lr
        tab[T_LAWQ] = addon._lq
        st[S_RH], st[S_QH] = addon.rate, addon.quad
        st[S_AAR], st[S_AAQ] = addon._out_r._acc, addon._out_q._acc
        sb, zb = _sections(addon._bpf), _filter_state(addon._bpf)
    else:
        sb, zb = np.zeros((1, 5)), np.zeros((1, 2))
    return {'cf': cf, 'tab': tab, 'st': st,
            'sc': _sections(ctrl._comp), 'zc': _filter_state(ctrl._comp),
            'sb': sb, 'zb': zb,
            'slr': _sections(dm._lr), 'zlr': _filter_state(dm._lr),
            'slq': _sections(dm._lq), 'zlq': _filter_state(dm._lq),
            'drift': float(plant._drift), 'period_s': float(plant._period_s),
            'seed': d.cfg.noise.seed}


def stacked_arrays(designs: Sequence[LoopDesign]) -> Dict[str, np.ndarray]:
    per = [member_arrays(d) for d in designs]
    out = {}
    for key in ('cf', 'tab', 'st', 'sc', 'zc', 'sb', 'zb', 'slr', 'zlr', 'slq', 'zlq'):
        shapes = {a[key].shape for a in per}
        if len(shapes) != 1:
            raise ValueError(f'ensemble members differ in the shape of {key}: {sorted(shapes)} '
                             '(filter orders and samples per cycle must be equal)')
        out[key] = np.ascontiguousarray(np.stack([a[key] for a in per]))
    for key in ('drift', 'period_s'):
        vals = {a[key] for a in per}
        if len(vals) != 1:
            raise ValueError(f'ensemble members differ in {key}')
        out[key] = per[0][key]
    out['seeds'] = [a['seed'] for a in per]
    return out


# ---------------------------------------------------------------------------
# the rate input, by chunks
# ---------------------------------------------------------------------------
def profile_values(sc, sampler: ScenarioSampler, j0: int, j1: int) -> np.ndarray:
    """``[sampler.sample(j)[1] for j in range(j0, j1)]`` (``sc``: its ScenarioParams), vectorised where exact.

    constant, step and ramp are elementwise comparisons, ``-`` and ``*`` on
    t = j / f_r, which numpy computes exactly as Python does; their sum is
    taken left to right from 0 like Python's ``sum``.  Other components
    (sine, chirp, csv: libm or bisect) are evaluated by the scenario's own
    profile function, sample by sample.  ``test_fast_engine`` holds both equal.
    """
    t = np.arange(j0, j1, dtype=np.float64) / sampler.rate_hz
    total = np.zeros(len(t))
    parts = {}
    for comp in sc.components:
        if comp == 'constant':
            parts[comp] = np.full(len(t), sc.constant_rate_rad_s)
        elif comp == 'step':
            parts[comp] = np.where(t >= sc.step_time_s, sc.step_rate_rad_s, 0.0)
        elif comp == 'ramp':
            parts[comp] = np.where(t >= sc.ramp_start_s,
                                   sc.ramp_slope_rad_s2 * (np.minimum(t, sc.ramp_end_s) - sc.ramp_start_s), 0.0)
        else:
            return np.array([float(sampler.profile(j / sampler.rate_hz)) for j in range(j0, j1)], dtype=np.float64)
    for comp in sc.components:
        total = total + parts[comp]
    return total


class RateTable:
    """The rate the plant holds at each loop sample, as ``engine.run_loop`` gets it from RateHold.

    Sample k's rate is that of the last scenario sample stamped at or before
    stamp(k) (a later one exists: the sampler never ends).  Stamps are
    computed from indices with numpy's rint (round half to even, like
    Python's round) and the values by :func:`profile_values`, so they are
    the same integers and floats as the sampler's.
    """

    def __init__(self, d: LoopDesign):
        self._sampler = ScenarioSampler(d.cfg)
        self._scenario = d.cfg.scenario
        self._period_ns = d.timebase.period_ns
        self._ns = 1e9 / self._sampler.rate_hz

    def rates(self, k0: int, k1: int) -> np.ndarray:
        t_first = int(round(k0 * self._period_ns))
        t_last = int(round((k1 - 1) * self._period_ns))
        j0 = max(0, int(t_first // self._ns) - 2)
        j1 = int(t_last // self._ns) + 4
        stamps = np.rint(np.arange(j0, j1, dtype=np.float64) * self._ns).astype(np.int64)
        if stamps[0] > t_first or stamps[-1] <= t_last:  # pragma: no cover - a margin of 2 samples
            raise ProtocolError(f'no rate_input sample held at {t_first}..{t_last} ns')
        if len(stamps) > 1 and not (np.diff(stamps) > 0).all():
            raise ProtocolError('rate_input stamps not increasing (scenario.sample_rate_hz too high)')
        values = profile_values(self._scenario, self._sampler, j0, j1)
        if not np.isfinite(values).all():
            raise InputError('non-finite rate_input')
        out = np.empty(k1 - k0)
        _hold(k0, self._period_ns, stamps, values, out)
        return out


# ---------------------------------------------------------------------------
# running
# ---------------------------------------------------------------------------
def _streams(d: LoopDesign, out: np.ndarray, true_out: np.ndarray, n: int, addon: bool, member: Optional[int]):
    D = d.output_decimation
    n_out = n // D
    ks = (np.arange(n_out, dtype=np.int64) + 1) * D - 1
    stamps = np.rint(ks.astype(np.float64) * d.timebase.period_ns).astype(np.int64)
    rows = {'conventional/rate_estimate': O_CONV_R, 'conventional/quadrature_estimate': O_CONV_Q}
    if addon:
        rows.update({'rate_estimate': O_RATE, 'quadrature_estimate': O_QUAD})
    streams = {}
    if n_out == 0:
        return streams
    for name in STREAM_NAMES:
        if name == 'rate_input':
            streams[name] = Stream(stamps, true_out.copy())
        elif name in rows:
            v = out[:, rows[name], :] if member is None else out[member, rows[name], :]
            streams[name] = Stream(stamps, np.ascontiguousarray(v))
    return streams


class _Run:
    """Kernel arrays of some members, advanced chunk by chunk."""

    def __init__(self, d0: LoopDesign, arrays: Dict, n: int):
        self.d0 = d0
        self.a = arrays
        self.n = n
        cfg = d0.cfg
        self.N = d0.samples_per_cycle
        self.D = d0.output_decimation
        self.block = d0.block_samples
        self.stale = d0.staleness_blocks
        self.addon = bool(cfg.addon.enabled)
        self.noise_on = bool(cfg.noise.enabled)
        M = arrays['cf'].shape[0]
        self.ring = np.zeros((M, self.stale + 1, 2))
        self.out = np.zeros((M, 4, n // self.D))
        self.rngs = [np.random.Generator(np.random.PCG64(s)) for s in arrays['seeds']] if self.noise_on else []

    def advance(self, k0: int, nk: int, rates: np.ndarray, m0: int, m1: int, noise: np.ndarray) -> None:
        """Members m0..m1-1 over samples k0..k0+nk-1 (noise: their draws for the chunk, or a dummy)."""
        if self.noise_on:
            per = 3 * NOISE_CHUNK_SAMPLES
            chunks = -(-nk // NOISE_CHUNK_SAMPLES)
            for g, m in enumerate(range(m0, m1)):
                rng = self.rngs[m]
                row = noise[g]
                for c in range(chunks):  # NoiseSource's draws: one standard_normal(3 * 4096) per chunk
                    fill_normals(rng, row[c * per:(c + 1) * per])
        a = self.a
        _kernel(k0, nk, self.N, self.D, self.block, self.stale, self.addon, self.noise_on, a['drift'],
                a['period_s'], m0, m1, rates, noise, a['cf'], a['tab'], a['sc'], a['sb'], a['slr'], a['slq'],
                a['st'], a['zc'], a['zb'], a['zlr'], a['zlq'], self.ring, self.out)


def _chunks(n: int, size: int):
    k0 = 0
    while k0 < n:
        nk = min(size, n - k0)
        yield k0, nk
        k0 += nk


def run(cfg_or_design, duration_s: Optional[float] = None) -> RunResult:
    """One gyro, like ``engine.run(cfg_or_design, duration_s)`` (no traces), compiled."""
    d = cfg_or_design if isinstance(cfg_or_design, LoopDesign) else build_design(cfg_or_design)
    if not HAVE_NUMBA:  # pragma: no cover
        from . import engine
        return engine.run(d, duration_s)
    n = d.timebase.samples_in(d.cfg.duration_s if duration_s is None else duration_s)
    arrays = stacked_arrays([d])
    t0 = time.perf_counter()
    r = _Run(d, arrays, n)
    table = RateTable(d)
    size = SUPER_CHUNKS * NOISE_CHUNK_SAMPLES
    noise = np.empty((1, 3 * size)) if r.noise_on else np.zeros((1, 1))
    true_out = np.zeros(n // r.D)
    acc = np.zeros(1)
    dinv = 1.0 / r.D
    for k0, nk in _chunks(n, size):
        rates = table.rates(k0, k0 + nk)
        _decimate(k0, rates, r.D, dinv, acc, true_out)
        r.advance(k0, nk, rates, 0, 1, noise)
    _check_finite(r.out)
    wall = time.perf_counter() - t0
    return RunResult(d, n, wall, _streams(d, r.out, true_out, n, r.addon, 0))


def default_threads() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover
        return max(1, os.cpu_count() or 1)


def run_ensemble(designs: Sequence[LoopDesign], duration_s: Optional[float] = None, threads: Optional[int] = None,
                 group: int = 16):
    """All members together, chunk by chunk (4096 samples, one noise chunk), split over ``threads`` threads.

    Within a chunk the kernel steps a group of ``group`` members one after the
    other (state in registers), then the next group; every member finishes a
    chunk before any starts the next one.  Equal to the plain ensemble bit for
    bit.  Returns an :class:`mems_gyro_core.ensemble.EnsembleResult` (kind
    'fast'); its wall time counts everything after the designs: kernel
    arrays, noise draws, the kernel, the streams.
    """
    from .ensemble import EnsembleResult
    designs = list(designs)
    d0 = designs[0]
    n = d0.timebase.samples_in(d0.cfg.duration_s if duration_s is None else duration_s)
    M = len(designs)
    threads = max(1, min(threads or default_threads(), M))
    size = NOISE_CHUNK_SAMPLES
    t0 = time.perf_counter()
    arrays = stacked_arrays(designs)
    r = _Run(d0, arrays, n)
    table = RateTable(d0)
    chunks = list(_chunks(n, size))
    rates = [table.rates(k0, k0 + nk) for k0, nk in chunks]
    true_out = np.zeros(n // r.D)
    acc = np.zeros(1)
    for (k0, nk), rt in zip(chunks, rates):
        _decimate(k0, rt, r.D, 1.0 / r.D, acc, true_out)
    bounds = np.linspace(0, M, threads + 1).astype(int)
    errors: List[BaseException] = []

    def work(lo: int, hi: int) -> None:
        try:
            noise = np.empty((group, 3 * size)) if r.noise_on else np.zeros((1, 1))
            for (k0, nk), rt in zip(chunks, rates):
                for g0 in range(lo, hi, group):
                    r.advance(k0, nk, rt, g0, min(hi, g0 + group), noise)
        except BaseException as exc:  # pragma: no cover - re-raised below
            errors.append(exc)

    if threads == 1:
        work(0, M)
    else:
        ts = [threading.Thread(target=work, args=(int(bounds[i]), int(bounds[i + 1])), daemon=True)
              for i in range(threads)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
    if errors:
        raise errors[0]
    _check_finite(r.out)
    streams = _streams(d0, r.out, true_out, n, r.addon, None)
    wall = time.perf_counter() - t0
    return EnsembleResult(designs, n, wall, streams, 'fast')


def _check_finite(out: np.ndarray) -> None:
    if not np.isfinite(out).all():
        bad = np.argwhere(~np.isfinite(out))[0]
        raise InputError(f'member {bad[0]} produced a non-finite output (the loop diverged)')
