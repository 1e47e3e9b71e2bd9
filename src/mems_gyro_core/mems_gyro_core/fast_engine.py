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
The compiled runners: one gyro, a stream of chunks, an ensemble on threads.

All three drive :func:`mems_gyro_core.kernel.advance_lanes`, which runs the
step objects' arithmetic (:mod:`mems_gyro_core.loop_math`) on the engine's
schedule for M members side by side.  The kernel's coefficients, tables and
initial state are read off the step objects' public ``coefficients()``, so
the kernel cannot disagree with them about a constant, and its noise is each
member's own PCG64 stream, drawn as :class:`blocks.NoiseSource` draws it.
So every stream equals the plain engine's bit for bit
(``test_fast_engine.py``, ``test_ensemble.py``).

* :class:`LoopStream` advances M gyros by chunks of loop samples, each
  member with its own true rate: what ``gyro_sensor`` runs (one gyro, or a
  triad whose axes see the body rate through their misalignment).
* :func:`run` is the plain engine's ``run`` for one gyro (scenario or rate source).
* :func:`run_ensemble` steps a Monte Carlo lot on one true rate, its lanes
  split over threads (the kernel releases the GIL).
"""

from __future__ import annotations

from dataclasses import dataclass
import os
import threading
import time
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import kernel as K
from .blocks import (AdaptiveAddon, ConventionalDemodulator, ForceBalanceController, InputError,
                     ProtocolError, SensePlant)
from .design import build_design, LoopDesign
from .drive_blocks import CoupledPlant, drive_noise_seed, DriveController
from .jit import HAVE_NUMBA, jit_kernel
from .kernel import (A_CONV_Q, A_CONV_R, A_QUAD, A_RATE, advance_lanes, B_QUAD, B_RATE,
                     C_A11, C_A12, C_A21, C_A22, C_B1, C_B2, C_DXY, C_FORCE_UNIT,
                     C_HALF_W0_A, C_HALF_W0_D, C_INV_FORCE_A, C_INV_FORCE_P, C_INV_Q0,
                     C_INV_W0_C, C_INV_W0_P, C_L11, C_L21, C_L22, C_Q0, C_SN, C_W0_A, C_W0_C,
                     C_W0_D, C_WXY, C_X, coefficient_rows, K_JA, K_JB, K_LA, K_LB, LANE_WIDTHS,
                     LANES, N_A, N_B, N_COEF, N_SCHED, N_TAB, S_QH, S_RH, S_THQ, S_THR, state_rows,
                     T_DQ, T_DR, T_FC0, T_FC1, T_FQ, T_FR, T_FS0, T_FS1, T_LQ, T_LR)
from .lane_device import DeviceLanes
from .members import check_members
from .normals import pcg64_states
from .results import (DRIVE_STREAM_NAMES, EnsembleResult, IMU_STREAM, RunResult, Stream,
                      STREAM_NAMES, TUNER_STREAM_NAMES)
from .scenario import ScenarioSampler

#: loop samples per kernel call of a stream (bounds the rate and output buffers)
CHUNK_SAMPLES = 1 << 16
#: lanes per kernel call of an ensemble: their state stays in the first-level cache
GROUP_LANES = LANES


# ---------------------------------------------------------------------------
# the kernel's arrays, from the step objects' coefficients
# ---------------------------------------------------------------------------
def _sections(secs) -> np.ndarray:
    return np.array([list(x) for x in secs], dtype=np.float64).reshape(-1, 5)


class LaneArrays:
    """Coefficients, tables and initial state of M members, lanes last (contiguous)."""

    def __init__(self, designs: Sequence[LoopDesign]):
        designs = list(designs)
        d0 = designs[0]
        self.designs = designs
        M = len(designs)
        plant_objects = [SensePlant(d) for d in designs]
        plants = [p.coefficients() for p in plant_objects]
        ctrls = [ForceBalanceController(d).coefficients() for d in designs]
        demods = [ConventionalDemodulator(d).coefficients() for d in designs]
        addons = [AdaptiveAddon(d).coefficients() if d.cfg.addon.enabled else None
                  for d in designs]
        n = d0.samples_per_cycle
        self.n_phase = n
        self.block = d0.block_samples
        self.stale = d0.staleness_blocks
        self.addon = bool(d0.cfg.addon.enabled)
        self.noise = bool(d0.cfg.noise.enabled)
        self.drift = float(plants[0].drift_per_s)
        self.period_s = float(plants[0].period_s)
        self.outputs = d0.outputs
        self.imu_outputs = d0.imu_outputs
        self.nc = len(ctrls[0].compensator)
        self.nl = len(demods[0].lowpass)
        self.nb = len(addons[0].bandpass) if self.addon else 0
        self.drive = d0.drive is not None
        drives = ([(CoupledPlant(d).coefficients(), DriveController(d).coefficients())
                   for d in designs] if self.drive else None)
        self.nd = len(drives[0][1].lowpass) if self.drive else 0
        for i, d in enumerate(designs):
            same = (d.samples_per_cycle == n and d.block_samples == self.block
                    and d.staleness_blocks == self.stale
                    and bool(d.cfg.addon.enabled) == self.addon
                    and bool(d.cfg.noise.enabled) == self.noise
                    and plants[i].drift_per_s == self.drift
                    and plants[i].period_s == self.period_s
                    and d.outputs == self.outputs and d.imu_outputs == self.imu_outputs
                    and len(ctrls[i].compensator) == self.nc
                    and len(demods[i].lowpass) == self.nl
                    and (not self.addon or len(addons[i].bandpass) == self.nb)
                    and (d.drive is not None) == self.drive
                    and (not self.drive or len(drives[i][1].lowpass) == self.nd))
            if not same:
                raise ValueError(f'member {i} does not share the schedule of member 0 (samples '
                                 'per cycle, block, staleness, noise, add-on and drive switches, '
                                 'drift, output rates, filter orders)')
        nd = self.nd
        nt = len(d0.tuner.bandpass) if d0.tuner is not None else 0
        cf = np.zeros((coefficient_rows(self.nc, self.nl, self.nb, nd, nt), M))
        tab = np.zeros((N_TAB, n, M))
        st = np.zeros((state_rows(self.nc, self.nl, self.nb, nd, nt), M))
        sec_l = N_COEF + 5 * self.nc
        sec_b = sec_l + 5 * self.nl
        for m in range(M):
            p, c, dm, a = plants[m], ctrls[m], demods[m], addons[m]
            (cf[C_A11, m], cf[C_A12, m], cf[C_A21, m], cf[C_A22, m], cf[C_B1, m],
             cf[C_B2, m]) = p.ab
            cf[C_L11, m], cf[C_L21, m], cf[C_L22, m] = p.chol
            cf[C_INV_FORCE_P, m], cf[C_INV_W0_P, m], cf[C_DXY, m], cf[C_X, m] = p.forcing
            cf[C_WXY, m] = p.w_xy
            cf[C_SN, m] = p.noise_std
            cf[C_Q0, m] = p.q0
            cf[C_INV_Q0, m] = c.inv_q0
            cf[C_FORCE_UNIT, m] = c.force_unit
            cf[C_INV_W0_C, m] = c.inv_w0
            cf[C_W0_C, m] = c.w0
            cf[C_W0_D, m] = dm.w0
            cf[C_HALF_W0_D, m] = dm.half_w0
            tab[T_FC0, :, m] = [f[0] for f in p.f_cos]
            tab[T_FC1, :, m] = [f[1] for f in p.f_cos]
            tab[T_FS0, :, m] = [f[0] for f in p.f_sin]
            tab[T_FS1, :, m] = [f[1] for f in p.f_sin]
            tab[T_FR, :, m] = c.fhat_rate
            tab[T_FQ, :, m] = c.fhat_quad
            tab[T_DR, :, m] = dm.demod_rate
            tab[T_DQ, :, m] = dm.demod_quad
            cf[N_COEF:sec_l, m] = _sections(c.compensator).ravel()
            cf[sec_l:sec_b, m] = _sections(dm.lowpass).ravel()
            st[S_THR, m], st[S_THQ, m] = c.theta0
            if a is not None:
                cf[C_INV_FORCE_A, m] = a.inv_force
                cf[C_W0_A, m] = a.w0
                cf[C_HALF_W0_A, m] = a.half_w0
                tab[T_LR, :, m] = a.law_rate
                tab[T_LQ, :, m] = a.law_quad
                cf[sec_b:sec_b + 5 * self.nb, m] = _sections(a.bandpass).ravel()
                st[S_RH, m], st[S_QH, m] = a.initial
            if self.drive:
                _fill_drive(cf[:, m], st[:, m], self.nc, self.nl, self.nb, *drives[m], c, dm, a)
        self.tuner = d0.tuner is not None
        self.nt = len(d0.tuner.bandpass) if self.tuner else 0
        if self.tuner:
            from .tuning import ModeTuner
            td = d0.tuner
            self.t_window, self.t_settle, self.t_stale = td.window, td.settle, td.staleness
            for i, d in enumerate(designs):
                t = d.tuner
                if t is None or (t.window, t.settle, t.staleness, len(t.bandpass)) != (
                        td.window, td.settle, td.staleness, self.nt):
                    raise ValueError(f'member {i} does not share the tuner schedule of member 0 '
                                     '(tuner.enabled, window, settle, staleness, band-pass order)')
            for m in range(M):
                _fill_tuner(cf[:, m], st[:, m], self.nc, self.nl, self.nb, self.nd,
                            ModeTuner(designs[m]).coefficients(), designs[m].tuner,
                            plant_objects[m])
        else:
            self.t_window, self.t_settle, self.t_stale = 1, 0, 0
        self.tune_records = np.zeros((0, K.N_O, M))
        self.device = DeviceLanes(plant_objects, ctrls, [d.cfg.noise.seed for d in designs])
        self.device.fill(cf)
        self.cf = cf
        self.tab = tab
        self.st = st
        self.rng = (pcg64_states([d.cfg.noise.seed for d in designs]) if self.noise
                    else np.zeros((4, M), dtype=np.uint64))
        self.rng_d = (pcg64_states([drive_noise_seed(d.cfg.noise.seed) for d in designs])
                      if self.noise and self.drive else np.zeros((4, M), dtype=np.uint64))
        self.ring = np.zeros((self.stale + 1, 2, M))
        sched = np.zeros(N_SCHED, dtype=np.int64)
        sched[K_LA] = self.outputs.end(1)
        sched[K_LB] = self.imu_outputs.end(1)
        self.sched = sched

    @property
    def members(self) -> int:
        return self.cf.shape[1]

    def advance(self, k0: int, nk: int, m0: int, m1: int, sched: np.ndarray, rates: np.ndarray,
                out_a: np.ndarray, out_b: np.ndarray, temps: Optional[np.ndarray] = None,
                trace_every: int = 0, out_t: Optional[np.ndarray] = None):
        """
        Lanes m0..m1-1 over samples k0..k0+nk-1 from ``sched`` (updated); (n_a, n_b) made.

        ``temps``: the temperatures of the update instants in the call
        (:meth:`DeviceLanes.temperatures`; default: the members' own sources).
        With ``trace_every``, the raw (nondimensional) rate and quadrature
        estimates of every sample k with k % trace_every == 0 go to
        ``out_t[i, 0|1, m]``; their number is :attr:`last_traces` after the call.
        """
        width = next(w for w in LANE_WIDTHS if w >= m1 - m0)
        dv = self.device
        tune = (self.t_window, self.t_stale) if self.tuner else None
        if temps is None:
            temps = dv.temperatures(k0, nk, tune=tune)
        j0 = self.tunes_before(k0)
        need = self.tunes_before(k0 + nk) + 1
        if self.tune_records.shape[0] < need:   # one thread at a time (run_ensemble reserves)
            grown = np.zeros((need + 16, K.N_O, self.members))
            grown[:self.tune_records.shape[0]] = self.tune_records
            self.tune_records = grown
        n_out_c = np.zeros(1, dtype=np.int64)
        na, nb, n_tr = advance_lanes(
            (0,) * width, (0,) * self.nc, (0,) * self.nl, (0,) * self.nb, (0,) * self.nd,
            k0, nk, m0, m1, self.n_phase, self.block, self.stale, self.addon,
            (0,) * int(self.noise), self.drift, self.period_s, self.outputs.samples_per_output,
            self.imu_outputs.samples_per_output, sched, self.cf, self.tab, self.st, self.rng,
            self.rng_d, self.ring, rates, rates.shape[1] > 1 or self.members == 1, out_a, out_b,
            *dv.switches(), temps, temps.shape[1] > 1, dv.dev, dv.rng_c, dv.phase_cs,
            (0,) * self.nt, self.t_window, self.t_settle, self.t_stale, self.tune_records[j0:],
            n_out_c, trace_every, _NO_TRACE if out_t is None else out_t)
        self.last_traces = n_tr
        return na, nb

    def tunes_before(self, k: int) -> int:
        """How many tuning commands apply before sample k (at staleness + h window, h >= 1)."""
        if not self.tuner:
            return 0
        return max(0, (k - 1 - self.t_stale) // self.t_window)

    def reserve_tunes(self, n: int) -> None:
        """Make room for the tuning records of samples 0..n-1 (before threads share them)."""
        need = self.tunes_before(n) + 1
        if self.tune_records.shape[0] < need:
            grown = np.zeros((need, K.N_O, self.members))
            grown[:self.tune_records.shape[0]] = self.tune_records
            self.tune_records = grown

    def tuner_streams(self, d: LoopDesign, n: int, member: Optional[int]) -> Dict[str, Stream]:
        """Return the tuner's streams of samples 0..n-1 (as engine.run_loop records them)."""
        if not self.tuner:
            return {}
        j = self.tunes_before(n)
        stamps = np.array([d.timebase.stamp_ns(self.t_stale + h * self.t_window)
                           for h in range(1, j + 1)], dtype=np.int64)
        rows = (K.O_VOLT, K.O_SHIFT, K.O_POWER, K.O_MISMATCH)
        out = {}
        for name, r in zip(TUNER_STREAM_NAMES, rows):
            v = self.tune_records[:j, r, :]
            out[name] = Stream(stamps, np.ascontiguousarray(v[:, member] if member is not None
                                                            else v.T))
        return out


_NO_TRACE = np.zeros((0, 2, 1))


def _fill_tuner(cf, st, nc, nl, nb, nd, tc, td, plant) -> None:
    """One lane's tuner block of ``cf`` and ``st`` from the step objects' coefficients."""
    c0 = K.tuner_coefficient_row0(nc, nl, nb, nd)
    cf[c0 + K.TC_INV_FORCE] = tc.inv_force
    cf[c0 + K.TC_GAIN] = tc.gain
    cf[c0 + K.TC_MAXSTEP] = tc.max_step
    cf[c0 + K.TC_MAXBOOST] = tc.max_boost
    cf[c0 + K.TC_DITHER] = tc.dither
    cf[c0 + K.TC_VB2], cf[c0 + K.TC_INVK], cf[c0 + K.TC_VMIN], cf[c0 + K.TC_VMAX] = tc.law
    cf[c0 + K.TC_PUNIT] = tc.power_unit
    (cf[c0 + K.TC_W2B], cf[c0 + K.TC_KAPPA], cf[c0 + K.TC_PVB2], cf[c0 + K.TC_PVMIN],
     cf[c0 + K.TC_PVMAX]) = td.plant_law
    cf[c0 + K.N_TCOEF:] = _sections(tc.bandpass).ravel()
    s0 = K.tuner_state_row0(nc, nl, nb, nd)
    st[s0 + K.TS_CENTER] = tc.initial
    st[s0 + K.TS_BOOST] = 1.0
    st[s0 + K.TS_DK] = plant._tune_dk
    st[s0 + K.TS_PV] = td.initial_voltage


def _fill_drive(cf, st, nc, nl, nb, plant, drive, ctrl, demod, addon) -> None:
    """One lane's drive-loop block of ``cf`` and ``st`` from the step objects' coefficients."""
    c0 = K.drive_coefficient_row0(nc, nl, nb)
    cf[c0 + K.DR_PHI0:c0 + K.DR_PHI0 + 16] = plant.phi0
    cf[c0 + K.DR_PHI1:c0 + K.DR_PHI1 + 16] = plant.phi1
    cf[c0 + K.DR_GAM0:c0 + K.DR_GAM0 + 8] = plant.gam0
    cf[c0 + K.DR_GAM1:c0 + K.DR_GAM1 + 8] = plant.gam1
    cf[c0 + K.DR_CHOL:c0 + K.DR_CHOL + 10] = plant.chol
    cf[c0 + K.DR_INV_FORCE], cf[c0 + K.DR_INV_W0] = plant.scale
    cf[C_SN] = plant.noise_std
    cf[C_Q0] = plant.q0
    cf[c0 + K.DR_SNX] = plant.noise_std_x
    cf[c0 + K.DR_CD:c0 + K.DR_CD + 4] = drive.nco
    cf[c0 + K.DR_KP], cf[c0 + K.DR_KIH] = drive.pll
    (cf[c0 + K.DR_X], cf[c0 + K.DR_FFF], cf[c0 + K.DR_KPA], cf[c0 + K.DR_KIAH],
     cf[c0 + K.DR_FMAX]) = drive.agc
    cf[c0 + K.DR_CA], cf[c0 + K.DR_SA] = drive.force_phase
    cf[c0 + K.DR_EPS2] = drive.eps2
    cf[c0 + K.DR_INV_Q0] = drive.inv_q0
    cf[c0 + K.DR_Q0] = drive.q0
    cf[c0 + K.DR_FORCE_UNIT] = drive.force_unit
    cf[c0 + K.DR_HZ] = drive.hz
    (fr, fq, inv_x, floor) = ctrl.drive
    cf[c0 + K.DR_FR_A], cf[c0 + K.DR_FR_B] = fr
    cf[c0 + K.DR_FQ_A], cf[c0 + K.DR_FQ_B] = fq
    cf[c0 + K.DR_INV_XM] = inv_x
    cf[c0 + K.DR_FLOOR] = floor
    cf[c0 + K.DR_DR_A], cf[c0 + K.DR_DR_B] = demod.drive[0]
    cf[c0 + K.DR_DQ_A], cf[c0 + K.DR_DQ_B] = demod.drive[1]
    if addon is not None:
        cf[c0 + K.DR_LR_A], cf[c0 + K.DR_LR_B] = addon.drive[0]
        cf[c0 + K.DR_LQ_A], cf[c0 + K.DR_LQ_B] = addon.drive[1]
    cf[c0 + K.N_DCOEF:] = _sections(drive.lowpass).ravel()
    s0 = K.drive_state_row0(nc, nl, nb)
    st[s0 + K.SD_C] = 1.0
    st[s0 + K.SD_WI] = 0.0
    st[s0 + K.SD_F] = drive.initial_force
    st[s0 + K.SD_AMP] = 0.0


def _max_outputs(nk: int, samples_per_output: float) -> int:
    return int(nk / samples_per_output) + 2


# ---------------------------------------------------------------------------
# streaming: LoopStream
# ---------------------------------------------------------------------------
@dataclass
class Outputs:
    """Outputs completed in one chunk: output j is stamped exactly j / f_o."""

    index: np.ndarray                 # j, int64
    stamps_ns: np.ndarray             # int64
    rate: np.ndarray                  # (M, n) adaptive rate estimate [rad/s]
    quadrature: np.ndarray            # (M, n) quadrature as an equivalent rate [rad/s]
    conventional_rate: Optional[np.ndarray] = None        # (M, n), estimates only
    conventional_quadrature: Optional[np.ndarray] = None


@dataclass
class ChunkOutput:
    """What one :meth:`LoopStream.advance` produced, at both output rates."""

    estimates: Outputs
    imu: Outputs


class LoopStream:
    """
    M gyros' closed loops on the compiled kernel, advanced chunk by chunk.

    Each member is one axis (one gyro, or the three of a triad) with its own
    imperfections and noise seed, sharing one schedule; ``advance`` takes
    each member's true rate along its sensed axis for the next loop samples.
    The numbers equal the plain engine's for the same per-sample rates.
    """

    def __init__(self, designs: Sequence[LoopDesign], imu_rate_hz: Optional[float] = None):
        designs = list(designs)
        if imu_rate_hz is not None and designs[0].imu_outputs.rate_hz != imu_rate_hz:
            designs = [build_design(d.cfg.with_values({'imu.rate_hz': float(imu_rate_hz)}))
                       for d in designs]
        check_members([d.cfg for d in designs], shared_rate=False)
        self.arrays = LaneArrays(designs)
        self.designs = designs
        self.timebase = designs[0].timebase
        self.k = 0

    @property
    def sample_rate_hz(self) -> float:
        return self.timebase.sample_rate_hz

    def temperature_sources(self):
        """Give each member's plant temperature source (set one to feed a live temperature)."""
        return self.arrays.device.plants

    @property
    def members(self) -> int:
        return self.arrays.members

    def advance(self, rates: np.ndarray, temperature_degc=None) -> ChunkOutput:
        """
        Run loop samples k..k+n-1 with ``rates`` (M, n) [rad/s]; the outputs they complete.

        ``temperature_degc`` (a scalar or one per member, with a temperature
        input configured) is held from sample k on, in place of the profile:
        what ``SensePlant.set_temperature`` does in the plain engine.
        """
        a = self.arrays
        rates = np.asarray(rates, dtype=np.float64)
        if rates.ndim == 1:
            rates = rates[None, :]
        if rates.shape[0] != a.members:
            raise ValueError(f'rates has {rates.shape[0]} rows for {a.members} members')
        if not np.isfinite(rates).all():
            raise InputError('non-finite rate given to LoopStream.advance')
        if temperature_degc is not None:
            a.device.set_temperature(temperature_degc)
        n = rates.shape[1]
        parts_a: List[np.ndarray] = []
        parts_b: List[np.ndarray] = []
        j_a0 = int(a.sched[K_JA])
        j_b0 = int(a.sched[K_JB])
        for c0 in range(0, n, CHUNK_SAMPLES):
            nk = min(CHUNK_SAMPLES, n - c0)
            r = np.ascontiguousarray(rates[:, c0:c0 + nk].T)
            out_a = np.zeros((_max_outputs(nk, a.outputs.samples_per_output), N_A, a.members))
            out_b = np.zeros((_max_outputs(nk, a.imu_outputs.samples_per_output), N_B,
                              a.members))
            na, nb = a.advance(self.k, nk, 0, a.members, a.sched, r, out_a, out_b)
            parts_a.append(out_a[:na])
            parts_b.append(out_b[:nb])
            self.k += nk
        return ChunkOutput(_outputs(a, parts_a, j_a0, a.outputs, True),
                           _outputs(a, parts_b, j_b0, a.imu_outputs, False))


def _outputs(a: LaneArrays, parts, j0: int, schedule, estimates: bool) -> Outputs:
    o = np.concatenate(parts) if parts else np.empty((0, N_A if estimates else N_B, a.members))
    index = np.arange(j0 + 1, j0 + 1 + len(o), dtype=np.int64)
    stamps = np.array([schedule.stamp_ns(int(j)) for j in index], dtype=np.int64)
    if estimates:
        return Outputs(index, stamps, o[:, A_RATE, :].T.copy(), o[:, A_QUAD, :].T.copy(),
                       o[:, A_CONV_R, :].T.copy(), o[:, A_CONV_Q, :].T.copy())
    return Outputs(index, stamps, o[:, B_RATE, :].T.copy(), o[:, B_QUAD, :].T.copy())


# ---------------------------------------------------------------------------
# the rate input, by chunks
# ---------------------------------------------------------------------------
def profile_values(sc, sampler: ScenarioSampler, j0: int, j1: int) -> np.ndarray:
    """
    Return ``[sampler.sample(j)[1] for j in range(j0, j1)]``, vectorised where exact.

    ``sc`` is the sampler's ScenarioParams.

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
                                   sc.ramp_slope_rad_s2 * (np.minimum(t, sc.ramp_end_s)
                                                           - sc.ramp_start_s), 0.0)
        else:
            return np.array([float(sampler.profile(j / sampler.rate_hz)) for j in range(j0, j1)],
                            dtype=np.float64)
    for comp in sc.components:
        total = total + parts[comp]
    return total


@jit_kernel
def _stamp(k, period_ns):  # pragma: no cover - compiled
    """Return stamp(k) = rint(k * period_ns): the one expression every sample's time comes from."""
    return np.int64(np.rint(k * period_ns))


@jit_kernel
def _first_at(k0, period_ns, s, lo, hi):  # pragma: no cover - compiled
    """
    Return the first i in [lo, hi] with stamp(k0 + i) >= s (hi if none below it).

    Requires lo == 0 or stamp(k0 + lo - 1) < s.  stamp is non-decreasing in k (a product by a
    positive float and rint are monotone), so the guess from the inverse only saves steps: the
    two walks that follow it decide on stamp itself, so the segment split falls between the
    very samples a per-sample walk would put on either side of ``s``.
    """
    i = np.int64(np.ceil((s - 0.5) / period_ns)) - k0
    i = min(max(i, lo), hi)
    while i > lo and _stamp(k0 + i - 1, period_ns) >= s:
        i -= 1
    while i < hi and _stamp(k0 + i, period_ns) < s:
        i += 1
    return i


@jit_kernel
def _hold(k0, period_ns, stamps, values, out):  # pragma: no cover - compiled
    """
    RateHold: out[i] = the value of the last scenario sample stamped at or before stamp(k0 + i).

    stamp(k) = rint(k * period_ns) (round half to even, like Python's round and numpy's rint);
    a sample before stamps[0] holds values[0], one at or after stamps[-1] holds values[-1]
    (RateTable passes stamps that start at or before stamp(k0) and end after the last sample).
    Each held segment's first and last sample are found once (:func:`_first_at`) and the
    segment is filled by one slice assignment: rounding every sample's time was gyro_sensor's
    main overhead over the kernel (issue 9).
    """
    n = out.shape[0]
    last = stamps.shape[0] - 1
    i = 0
    j = 0
    while i < n:
        ts = _stamp(k0 + i, period_ns)
        while j < last and stamps[j + 1] <= ts:
            j += 1
        end = n if j == last else _first_at(k0, period_ns, stamps[j + 1], i + 1, n)
        out[i:end] = values[j]       # a fill numba vectorises (a scalar loop it did not)
        i = end


class RateTable:
    """
    The scenario's rate at each loop sample, as ``engine.run_loop`` gets it from RateHold.

    Sample k's rate is that of the last scenario sample stamped at or before
    stamp(k) (a later one exists: the sampler never ends).  Stamps are
    computed from indices with numpy's rint (round half to even, like
    Python's round) and the values by :func:`profile_values`, so they are
    the same integers and floats as the sampler's.  A rate source: any object
    with this ``rates`` method can stand in for it.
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
        if stamps[0] > t_first or stamps[-1] <= t_last:  # pragma: no cover - a margin of 2
            raise ProtocolError(f'no rate_input sample held at {t_first}..{t_last} ns')
        if len(stamps) > 1 and not (np.diff(stamps) > 0).all():
            raise ProtocolError('rate_input stamps not increasing (scenario.sample_rate_hz too '
                                'high)')
        values = profile_values(self._scenario, self._sampler, j0, j1)
        if not np.isfinite(values).all():
            raise InputError('non-finite rate_input')
        out = np.empty(k1 - k0)
        _hold(k0, self._period_ns, stamps, values, out)
        return out


@jit_kernel
def _decimate(values, length, count, total, out, ends):  # pragma: no cover - compiled
    """
    OutputDecimator.push over ``values``: state (length, count, total); means into ``out``.

    ``ends[e]`` is the length of the interval after the e-th one this call closes; returns
    the number of means written.
    """
    n_out = 0
    c = count[0]
    acc = total[0]
    ln = length[0]
    e = 0
    for i in range(values.shape[0]):
        acc += values[i]
        c += 1
        if c == ln:
            out[n_out] = acc / c
            n_out += 1
            ln = ends[e]
            e += 1
            c = 0
            acc = 0.0
    count[0] = c
    total[0] = acc
    length[0] = ln
    return n_out


class _TrueRateMeans:
    """The engine's ``rate_input`` stream: the true rate averaged like the estimates."""

    def __init__(self, schedule, n: int):
        self.schedule = schedule
        n_out = schedule.outputs_in(n)
        self.out = np.empty(n_out + 2)
        self.n = 0
        self.j = 0
        self.length = np.array([schedule.end(1)], dtype=np.int64)
        self.count = np.zeros(1, dtype=np.int64)
        self.total = np.zeros(1)

    def push(self, values: np.ndarray) -> None:
        s = self.schedule
        j = self.j
        k_max = len(values) // int(s.samples_per_output) + 3
        ends = np.array([s.end(j + e + 2) - s.end(j + e + 1) for e in range(k_max)],
                        dtype=np.int64)
        made = _decimate(values, self.length, self.count, self.total, self.out[self.n:], ends)
        self.n += made
        self.j += made


# ---------------------------------------------------------------------------
# running
# ---------------------------------------------------------------------------
def _streams(d: LoopDesign, out_a: np.ndarray, out_b: np.ndarray, true_means: np.ndarray,
             addon: bool, member: Optional[int], drive: bool = False) -> Dict[str, Stream]:
    streams: Dict[str, Stream] = {}
    rows = {'conventional/rate_estimate': A_CONV_R, 'conventional/quadrature_estimate': A_CONV_Q}
    if addon:
        rows.update({'rate_estimate': A_RATE, 'quadrature_estimate': A_QUAD})
    if drive:
        rows.update(zip(DRIVE_STREAM_NAMES, (K.A_DAMP, K.A_DFREQ, K.A_DERR)))
    n_a = len(out_a)
    stamps_a = np.array([d.outputs.stamp_ns(j) for j in range(1, n_a + 1)], dtype=np.int64)
    for name in STREAM_NAMES + DRIVE_STREAM_NAMES:
        if name == 'rate_input' and len(true_means):
            streams[name] = Stream(stamps_a, true_means.copy())
        elif name in rows and n_a:
            v = out_a[:, rows[name], :].T if member is None else out_a[:, rows[name], member]
            streams[name] = Stream(stamps_a, np.ascontiguousarray(v))
    if addon and len(out_b):
        stamps_b = np.array([d.imu_outputs.stamp_ns(j) for j in range(1, len(out_b) + 1)],
                            dtype=np.int64)
        v = out_b[:, B_RATE, :].T if member is None else out_b[:, B_RATE, member]
        streams[IMU_STREAM] = Stream(stamps_b, np.ascontiguousarray(v))
    return streams


def run(cfg_or_design, duration_s: Optional[float] = None, rate_source=None,
        temperature_source=None, trace_every: int = 0) -> RunResult:
    """
    One gyro, like ``engine.run`` with the same rate and temperature sources.

    With ``trace_every`` the result has ``engine.run``'s traces of the raw
    estimates (``rate_hat``, ``quad_hat``, ``t_s``: every ``trace_every``
    samples, the same numbers), so long runs that need them take the kernel.
    """
    d = cfg_or_design if isinstance(cfg_or_design, LoopDesign) else build_design(cfg_or_design)
    if not HAVE_NUMBA:  # pragma: no cover
        from . import engine
        return engine.run(d, duration_s, rate_source=rate_source,
                          temperature_source=temperature_source, trace=trace_every > 0,
                          trace_every=max(1, trace_every))
    n = d.timebase.samples_in(d.cfg.duration_s if duration_s is None else duration_s)
    t0 = time.perf_counter()
    a = LaneArrays([d])
    if temperature_source is not None:
        a.device.plants[0].temperature = temperature_source
    source = rate_source if rate_source is not None else RateTable(d)
    n_a = d.outputs.outputs_in(n)
    n_b = d.imu_outputs.outputs_in(n)
    out_a = np.zeros((n_a + 2, N_A, 1))
    out_b = np.zeros((n_b + 2, N_B, 1))
    out_t = np.zeros(((n + trace_every - 1) // trace_every if trace_every > 0 else 0, 2, 1))
    means = _TrueRateMeans(d.outputs, n)
    ja = jb = jt = 0
    for k0 in range(0, n, CHUNK_SAMPLES):
        nk = min(CHUNK_SAMPLES, n - k0)
        rates = np.ascontiguousarray(source.rates(k0, k0 + nk), dtype=np.float64)
        if rates.shape != (nk,):
            raise ValueError(f'rate source gave shape {rates.shape} for {nk} samples')
        if not np.isfinite(rates).all():
            raise InputError(f'non-finite rate from the rate source in samples {k0}..{k0 + nk}')
        means.push(rates)
        na, nb = a.advance(k0, nk, 0, 1, a.sched, rates.reshape(nk, 1), out_a[ja:], out_b[jb:],
                           trace_every=trace_every, out_t=out_t[jt:])
        ja += na
        jb += nb
        jt += a.last_traces
    _check_finite(out_a[:ja])
    wall = time.perf_counter() - t0
    traces = {}
    if trace_every > 0 and a.addon:
        s = d.scales
        traces = {'rate_hat': out_t[:jt, 0, 0] * s.omega0_rad_s,
                  'quad_hat': out_t[:jt, 1, 0] * (0.5 * s.omega0_rad_s),
                  't_s': np.arange(0, n, trace_every) * d.timebase.period_s}
    streams = _streams(d, out_a[:ja], out_b[:jb], means.out[:means.n], a.addon, 0, a.drive)
    streams.update(a.tuner_streams(d, n, 0))
    return RunResult(d, n, wall, streams, traces)


def default_threads() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover
        return max(1, os.cpu_count() or 1)


def on_threads(groups: Sequence[Tuple[int, int]], threads: int,
               work: Callable[[int, int], None]) -> None:
    """
    Run ``work(g0, g1)`` for every group of lanes on ``threads`` threads.

    Each thread takes the next group not yet taken (a shared queue, not a
    fixed deal): a thread slowed by another process on its core takes fewer
    groups, so the threads end together.  The kernel releases the GIL, so
    the threads run at once; the first error of any thread is raised here,
    after all have ended, and stops the others at their next group.
    """
    errors: List[BaseException] = []
    queue = iter(list(groups))
    lock = threading.Lock()

    def run() -> None:
        try:
            while not errors:
                with lock:
                    g = next(queue, None)
                if g is None:
                    return
                work(*g)
        except BaseException as exc:  # pragma: no cover - re-raised below
            errors.append(exc)

    if threads <= 1:
        run()
    else:
        ts = [threading.Thread(target=run, daemon=True) for _ in range(threads)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
    if errors:
        raise errors[0]


def run_ensemble(designs: Sequence[LoopDesign], duration_s: Optional[float] = None,
                 threads: Optional[int] = None, group: int = GROUP_LANES) -> EnsembleResult:
    """
    All members on one true rate, their lanes split over ``threads`` threads.

    The lanes are cut into groups of at most ``group`` lanes, as equal as
    can be (1000 members: 16 groups of 62 or 63 lanes), and each thread
    takes the next group not yet taken and runs it through the whole run,
    chunk by chunk (the group's state stays in the first-level cache): a
    thread slowed by another process on its core takes fewer groups, so the
    threads end together.  The noise is drawn inside the kernel, so no
    thread holds the GIL nor makes a Python call per member.  Equal to the
    plain ensemble bit for bit.  The wall time counts everything after the
    designs: kernel arrays, the kernel, the streams; ``stepping_s`` the
    threads' span alone (from the first start to the last end).
    """
    designs = list(designs)
    check_members([d.cfg for d in designs])
    d0 = designs[0]
    n = d0.timebase.samples_in(d0.cfg.duration_s if duration_s is None else duration_s)
    M = len(designs)
    threads = max(1, min(threads or default_threads(), M))
    t0 = time.perf_counter()
    a = LaneArrays(designs)
    table = RateTable(d0)
    chunks = [(k0, min(CHUNK_SAMPLES, n - k0)) for k0 in range(0, n, CHUNK_SAMPLES)]
    rates = [np.ascontiguousarray(table.rates(k0, k0 + nk).reshape(nk, 1)) for k0, nk in chunks]
    means = _TrueRateMeans(d0.outputs, n)
    for r in rates:
        means.push(r[:, 0])
    n_a = d0.outputs.outputs_in(n)
    n_b = d0.imu_outputs.outputs_in(n)
    out_a = np.zeros((n_a + 2, N_A, M))
    out_b = np.zeros((n_b + 2, N_B, M))
    a.reserve_tunes(n)
    groups = lane_groups(M, group)
    made = [(0, 0)] * len(groups)

    def work(g0: int, g1: int) -> None:
        sched = a.sched.copy()
        ja = jb = 0
        for (k0, nk), r in zip(chunks, rates):
            na, nb = a.advance(k0, nk, g0, g1, sched, r, out_a[ja:], out_b[jb:])
            ja += na
            jb += nb
        made[groups.index((g0, g1))] = (ja, jb)

    t_step = time.perf_counter()
    on_threads(groups, threads, work)
    stepping = time.perf_counter() - t_step
    ja, jb = made[0]
    _check_finite(out_a[:ja])
    streams = _streams(d0, out_a[:ja], out_b[:jb], means.out[:means.n], a.addon, None, a.drive)
    streams.update(a.tuner_streams(d0, n, None))
    wall = time.perf_counter() - t0
    return EnsembleResult(designs, n, wall, streams, 'fast', stepping_s=stepping)


def lane_groups(members: int, group: int = GROUP_LANES) -> List[tuple]:
    """Lanes 0..members-1 cut into the fewest groups of at most ``group``, sizes within one."""
    count = -(-members // max(1, group))
    base, extra = divmod(members, count)
    out, m0 = [], 0
    for i in range(count):
        m1 = m0 + base + (1 if i < extra else 0)
        out.append((m0, m1))
        m0 = m1
    return out


def _check_finite(out: np.ndarray) -> None:
    if not np.isfinite(out).all():
        bad = np.argwhere(~np.isfinite(out))[0]
        raise InputError(f'member {bad[-1]} produced a non-finite output (the loop diverged)')
