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
The kernel's arrays of M members, read off the step objects' coefficients.

:func:`mems_gyro_core.kernel.advance_lanes` takes plain arrays, lanes last;
:class:`LaneArrays` packs them from each member's ``coefficients()`` (plant,
controller, demodulator, add-on, drive loop, tuner, device) and checks that the
members share one schedule, so the kernel cannot disagree with the step objects
about a constant.  Every compiled runner (:mod:`mems_gyro_core.fast_engine`,
:mod:`mems_gyro_core.loop_stream`, :mod:`mems_gyro_core.lanes`) steps through it.
"""

from __future__ import annotations

from typing import Callable, Dict, Optional, Sequence

import numpy as np

from . import kernel as K
from .blocks import AdaptiveAddon, ConventionalDemodulator, ForceBalanceController, SensePlant
from .design import LoopDesign
from .drive_blocks import CoupledPlant, drive_noise_seed, DriveController
from .kernel import (advance_lanes, C_A11, C_A12, C_A21, C_A22, C_B1, C_B2, C_DXY, C_FORCE_UNIT,
                     C_HALF_W0_A, C_HALF_W0_D, C_INV_FORCE_A, C_INV_FORCE_P, C_INV_Q0,
                     C_INV_W0_C, C_INV_W0_P, C_L11, C_L21, C_L22, C_Q0, C_SN, C_W0_A, C_W0_C,
                     C_W0_D, C_WXY, C_X, coefficient_rows, K_LA, K_LB, LANE_WIDTHS, N_COEF,
                     N_SCHED, N_TAB, S_QH, S_RH, S_THQ, S_THR, state_rows, T_DQ, T_DR, T_FC0,
                     T_FC1, T_FQ, T_FR, T_FS0, T_FS1, T_LQ, T_LR)
from .lane_device import DeviceLanes
from .normals import pcg64_states
from .results import Stream, TUNER_STREAM_NAMES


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
                trace_every: int = 0, out_t: Optional[np.ndarray] = None,
                on_kernel: Optional[Callable[[], None]] = None):
        """
        Lanes m0..m1-1 over samples k0..k0+nk-1 from ``sched`` (updated); (n_a, n_b) made.

        ``temps``: the temperatures of the update instants in the call
        (:meth:`DeviceLanes.temperatures`; default: the members' own sources).
        With ``trace_every``, the raw (nondimensional) rate and quadrature
        estimates of every sample k with k % trace_every == 0 go to
        ``out_t[i, 0|1, m]``; their number is :attr:`last_traces` after the call.
        ``on_kernel`` is called just before the compiled kernel starts, which
        releases the GIL (:class:`~mems_gyro_core.kernel_thread.KernelThread`).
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
        if on_kernel is not None:
            on_kernel()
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
    st[s0 + K.TS_DK] = plant.tuning_delta_k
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
