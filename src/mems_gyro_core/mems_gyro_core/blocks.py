"""The loop's blocks as step objects: the one implementation of the algorithm.

Each ROS node wraps exactly one of these and calls it unchanged; the
reference engine (:mod:`mems_gyro_core.engine`) wires the same objects in one
process.  Their boundaries are SI floats (what the messages carry), their
insides nondimensional, and their per-sample work plain Python floats with
the drive phase looked up by ``k % N``.

Sample k covers [t_k, t_k+1): the plant's measurement of sample k is taken at
t_k, the force computed from it is held over the sample (zero-order hold, no
extra delay), and the add-on's compensation computed from u_C up to the end
of block b is applied from sample (b + 1 + staleness) * block_samples.

The per-sample arithmetic is elementwise ``+ - *`` only, so the same methods
also run a Monte Carlo ensemble (:mod:`mems_gyro_core.ensemble`): there each
per-member float is a numpy array of shape (M,), the finiteness checks go
through ``self._finite`` (``math.isfinite`` here, an all-members check in an
ensemble) and the noise comes from an :class:`EnsembleNoiseSource`.  numpy
does IEEE double ``+ - *`` elementwise exactly like Python floats, so each
member equals a single run of its own configuration bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np

from .design import LoopDesign


class ProtocolError(RuntimeError):
    """A loop message arrived out of order, twice, or not at all."""


class InputError(ValueError):
    """A non-finite or otherwise unusable value offered to a block."""


NOISE_CHUNK_SAMPLES = 4096


class NoiseSource:
    """Seeded Gaussian draws, three per sample: [n_k, w1_k, w2_k].

    Drawn in fixed chunks so that the stream (and so the run) depends only
    on the seed, never on how the caller batches its work.
    """

    __slots__ = ('_rng', '_buf', '_pos')

    def __init__(self, seed: int):
        self._rng = np.random.Generator(np.random.PCG64(seed))
        self._buf: List[float] = []
        self._pos = 0

    def take3(self) -> Tuple[float, float, float]:
        if self._pos >= len(self._buf):
            self._buf = self._rng.standard_normal(3 * NOISE_CHUNK_SAMPLES).tolist()
            self._pos = 0
        p = self._pos
        self._pos = p + 3
        b = self._buf
        return b[p], b[p + 1], b[p + 2]


def all_finite(x) -> bool:
    """``math.isfinite`` for a scalar or for every member of an ensemble array."""
    return bool(np.isfinite(x).all())


class EnsembleNoiseSource:
    """M independent :class:`NoiseSource` streams stepped together: take3 gives three (M,) arrays.

    Member i draws exactly what ``NoiseSource(seed_i)`` draws, in the same
    chunks: each member's generator fills its own chunk of
    3 * NOISE_CHUNK_SAMPLES normals (the same ``standard_normal`` call), and
    the chunks are transposed so that sample p's draws are contiguous across
    members.
    """

    __slots__ = ('_rngs', '_buf', '_pos', '_raw')

    def __init__(self, sources: Sequence[NoiseSource]):
        self._rngs = [s._rng for s in sources]
        self._raw = np.empty((len(self._rngs), 3 * NOISE_CHUNK_SAMPLES))
        self._buf = np.empty((0, 3, len(self._rngs)))
        self._pos = 0

    @classmethod
    def from_seeds(cls, seeds: Sequence[int]) -> 'EnsembleNoiseSource':
        return cls([NoiseSource(s) for s in seeds])

    def take3(self):
        if self._pos >= len(self._buf):
            raw = self._raw
            for i, rng in enumerate(self._rngs):
                raw[i] = rng.standard_normal(3 * NOISE_CHUNK_SAMPLES)
            self._buf = np.ascontiguousarray(raw.reshape(len(self._rngs), NOISE_CHUNK_SAMPLES, 3).transpose(1, 2, 0))
            self._pos = 0
        t = self._buf[self._pos]
        self._pos += 1
        return t[0], t[1], t[2]


class SensePlant:
    """Sense axis of the gyro, drive held at X sin(w_x t), exact ZOH stepping."""

    def __init__(self, design: LoopDesign):
        d = design
        self.design = d
        s = d.scales
        self._n = d.samples_per_cycle
        (self._a11, self._a12), (self._a21, self._a22) = d.plant_d.ad
        self._b1, self._b2 = d.plant_d.bd
        self._fc = d.plant_d.cos_forcing
        self._fs = d.plant_d.sin_forcing
        self._l11, self._l21, self._l22 = d.plant_d.noise_chol
        self._sn = d.plant_d.position_noise_std
        self._noise = NoiseSource(d.cfg.noise.seed) if d.cfg.noise.enabled else None
        self._X = d.plant.drive_amplitude
        self._wxy = d.plant.omega_xy
        self._dxy = d.plant.d_xy
        self._drift = d.cfg.scenario.quadrature_drift_per_s
        self._period_s = d.timebase.period_s
        self._drive = d.drive_position
        self._inv_force = 1.0 / s.force_n
        self._inv_w0 = 1.0 / s.omega0_rad_s
        self._q0 = s.length_m
        self.k = 0
        self.y = 0.0
        self.v = 0.0
        self._w1 = self._w2 = 0.0
        self._measured = False
        self._finite = math.isfinite

    def measure(self) -> Tuple[int, float, float]:
        """(k, drive x [m], measured sense y [m]) of the current sample."""
        if self._measured:
            raise ProtocolError(f'plant sample {self.k} measured twice')
        if self._noise is not None:
            n, self._w1, self._w2 = self._noise.take3()
            y = self.y + self._sn * n
        else:
            y = self.y
        self._measured = True
        p = self.k % self._n
        return self.k, self._drive[p] * self._q0, y * self._q0

    def advance(self, force_n: float, rate_rad_s: float) -> None:
        """Hold ``force_n`` over sample k (rate held too) and move to k + 1."""
        if not self._measured:
            raise ProtocolError(f'plant sample {self.k} advanced before it was measured')
        if not (self._finite(force_n) and self._finite(rate_rad_s)):
            raise InputError(f'non-finite input at sample {self.k}: force {force_n}, rate {rate_rad_s}')
        p = self.k % self._n
        u = force_n * self._inv_force
        X = self._X
        ac = -(2.0 * rate_rad_s * self._inv_w0 + self._dxy) * X
        wxy = self._wxy
        if self._drift != 0.0:
            wxy = wxy * (1.0 + self._drift * self.k * self._period_s)
        as_ = -wxy * X
        fc = self._fc[p]
        fs = self._fs[p]
        y = self.y
        v = self.v
        ny = self._a11 * y + self._a12 * v + self._b1 * u + ac * fc[0] + as_ * fs[0]
        nv = self._a21 * y + self._a22 * v + self._b2 * u + ac * fc[1] + as_ * fs[1]
        if self._noise is not None:
            w1 = self._w1
            ny += self._l11 * w1
            nv += self._l21 * w1 + self._l22 * self._w2
        self.y = ny
        self.v = nv
        self.k += 1
        self._measured = False


@dataclass(frozen=True)
class Compensation:
    """theta_hat for f_hat, and the first sample it applies to (SI)."""

    applies_from: int
    rate_rad_s: float
    quadrature_rad_s: float  # quadrature as an equivalent rate


class OutputDecimator:
    """Boxcar mean over each output interval of ``decimation`` samples.

    The estimate topics run at output_rate_hz; a mean (rather than a pick)
    keeps the 2 w_x ripple of the raw estimate from aliasing into them.
    """

    __slots__ = ('decimation', '_acc', '_count', '_inv')

    def __init__(self, decimation: int):
        self.decimation = decimation
        self._acc = 0.0
        self._count = 0
        self._inv = 1.0 / decimation

    def push(self, x: float) -> Optional[float]:
        self._acc += x
        self._count += 1
        if self._count == self.decimation:
            m = self._acc * self._inv
            self._acc = 0.0
            self._count = 0
            return m
        return None


class ConventionalDemodulator:
    """cos/sin demodulation and Butterworth low-pass of the balancing force (Sec. III-B)."""

    def __init__(self, design: LoopDesign):
        d = design
        self._n = d.samples_per_cycle
        self._dr = d.demod_rate
        self._dq = d.demod_quad
        self._lr = d.lowpass_filter()
        self._lq = d.lowpass_filter()
        self._w0 = d.scales.omega0_rad_s
        self._half_w0 = 0.5 * d.scales.omega0_rad_s
        self._out_r = OutputDecimator(d.output_decimation)
        self._out_q = OutputDecimator(d.output_decimation)
        self.rate = 0.0
        self.quadrature = 0.0

    def step(self, k: int, u: float) -> Optional[Tuple[float, float]]:
        """Feed the nondim balancing force of sample k; returns SI (rate, quadrature) at output instants."""
        p = k % self._n
        r = self._lr.step(u * self._dr[p])
        q = self._lq.step(u * self._dq[p])
        self.rate = r
        self.quadrature = q
        mr = self._out_r.push(r)
        mq = self._out_q.push(q)
        if mr is None:
            return None
        return mr * self._w0, mq * self._half_w0


class ForceBalanceController:
    """Inner loop: u = u_C - f_hat with u_C = -C(z) y, plus the conventional readout."""

    def __init__(self, design: LoopDesign):
        d = design
        self.design = d
        s = d.scales
        self._n = d.samples_per_cycle
        self._comp = d.compensator_filter()
        self._inv_q0 = 1.0 / s.length_m
        self._fscale = s.force_n
        self._fr = d.fhat_rate
        self._fq = d.fhat_quad
        self._addon = d.cfg.addon.enabled
        self._inv_w0 = 1.0 / s.omega0_rad_s
        self._scales = s
        a = d.cfg.addon
        self.theta_rate = s.rate_to_nd(a.initial_rate_rad_s) if self._addon else 0.0
        self.theta_quad = s.quadrature_from_rate_si(a.initial_quadrature_rad_s) if self._addon else 0.0
        self._block = d.block_samples
        self._stale = d.staleness_blocks
        self._next_due = (1 + self._stale) * self._block  # applies_from of the next compensation
        self._pending: List[Compensation] = []
        self.demodulator = ConventionalDemodulator(d)
        self.k = 0
        self._finite = math.isfinite

    # -- compensation from the add-on -------------------------------------
    def offer_compensation(self, comp: Compensation) -> None:
        expected = self._next_due + len(self._pending) * self._block
        if comp.applies_from != expected:
            kind = 'duplicate or stale' if comp.applies_from < expected else 'gap:'
            raise ProtocolError(f'compensation for sample {comp.applies_from} received, expected {expected} '
                                f'({kind} message: is a second add-on running on this namespace?)')
        if not (self._finite(comp.rate_rad_s) and self._finite(comp.quadrature_rad_s)):
            raise InputError(f'non-finite compensation for sample {comp.applies_from}')
        self._pending.append(comp)

    def waiting_for_compensation(self, k: int) -> bool:
        """True when sample k needs a compensation that has not arrived (the caller must wait)."""
        return self._addon and k >= self._next_due and not self._pending

    def step(self, k: int, y_meas_m: float) -> Tuple[float, float]:
        """Force [N] to hold over sample k, and u_C [N], from the measurement of sample k."""
        if k != self.k:
            raise ProtocolError(f'controller got sample {k}, expected {self.k}'
                                + (' (duplicate)' if k < self.k else ' (gap)'))
        if not self._finite(y_meas_m):
            raise InputError(f'non-finite position at sample {k}: {y_meas_m}')
        if self._addon:
            if k >= self._next_due:
                if not self._pending:
                    raise ProtocolError(f'sample {k} needs the compensation due at {self._next_due}; not received')
                c = self._pending.pop(0)
                self.theta_rate = c.rate_rad_s * self._inv_w0
                self.theta_quad = self._scales.quadrature_from_rate_si(c.quadrature_rad_s)
                self._next_due += self._block
        p = k % self._n
        u_c = -self._comp.step(y_meas_m * self._inv_q0)
        u = u_c - (self.theta_rate * self._fr[p] + self.theta_quad * self._fq[p])
        self.conventional = self.demodulator.step(k, u)
        self.k = k + 1
        fs = self._fscale
        return u * fs, u_c * fs


class AdaptiveAddon:
    """Band-pass filter and parameter adaptation law (eq. 12) on u_C."""

    def __init__(self, design: LoopDesign):
        d = design
        self.design = d
        s = d.scales
        self._n = d.samples_per_cycle
        self._bpf = d.bandpass_filter()
        self._lr = d.law_rate
        self._lq = d.law_quad
        self._inv_force = 1.0 / s.force_n
        self._scales = s
        a = d.cfg.addon
        self.rate = s.rate_to_nd(a.initial_rate_rad_s)
        self.quad = s.quadrature_from_rate_si(a.initial_quadrature_rad_s)
        self._block = d.block_samples
        self._stale = d.staleness_blocks
        self._out_r = OutputDecimator(d.output_decimation)
        self._out_q = OutputDecimator(d.output_decimation)
        self._w0 = s.omega0_rad_s
        self._half_w0 = 0.5 * s.omega0_rad_s
        self.k = 0
        self.estimate: Optional[Tuple[float, float]] = None
        self.e_b = 0.0
        self._finite = math.isfinite

    def step(self, k: int, u_c_n: float) -> Optional[Compensation]:
        """Process u_C of sample k; returns the block's compensation at a block end.

        After the call, ``self.estimate`` holds the SI (rate, quadrature)
        output when sample k closes an output interval, else None.
        """
        if k != self.k:
            raise ProtocolError(f'add-on got u_C of sample {k}, expected {self.k}'
                                + (' (duplicate)' if k < self.k else ' (gap)'))
        if not self._finite(u_c_n):
            raise InputError(f'non-finite u_C at sample {k}: {u_c_n}')
        p = k % self._n
        eb = self._bpf.step(u_c_n * self._inv_force)
        self.e_b = eb
        r = self.rate + self._lr[p] * eb
        q = self.quad + self._lq[p] * eb
        self.rate = r
        self.quad = q
        mr = self._out_r.push(r)
        mq = self._out_q.push(q)
        self.estimate = None if mr is None else (mr * self._w0, mq * self._half_w0)
        self.k = k + 1
        if (k + 1) % self._block == 0:
            return Compensation((k + 1) + self._stale * self._block, r * self._w0, q * self._half_w0)
        return None


class RateHold:
    """The rate input the plant holds: each scenario sample until the next one's stamp.

    ``value_at(stamp)`` needs a sample stamped later than ``stamp`` (or the
    end of the scenario), so the plant never guesses a rate it does not
    have; ``ready`` says whether it may proceed.
    """

    def __init__(self) -> None:
        self._stamps: List[int] = []
        self._values: List[float] = []
        self._i = 0
        self.finished = False

    def push(self, stamp_ns: int, value: float) -> None:
        if self._stamps and stamp_ns <= self._stamps[-1]:
            raise ProtocolError(f'rate_input stamp {stamp_ns} ns not after the previous {self._stamps[-1]} ns '
                                '(duplicate or reordered: is a second scenario running on this namespace?)')
        if not math.isfinite(value):
            raise InputError(f'non-finite rate_input at {stamp_ns} ns: {value}')
        if not self._stamps and stamp_ns != 0:
            raise ProtocolError(f'the first rate_input sample is stamped {stamp_ns} ns; it must start at 0')
        self._stamps.append(stamp_ns)
        self._values.append(value)

    def ready(self, stamp_ns: int) -> bool:
        if not self._stamps:
            return False
        return self.finished or self._stamps[-1] > stamp_ns

    def value_at(self, stamp_ns: int) -> float:
        st = self._stamps
        i = self._i
        if not st or stamp_ns < st[0]:
            raise ProtocolError(f'no rate_input sample at or before {stamp_ns} ns')
        while i + 1 < len(st) and st[i + 1] <= stamp_ns:
            i += 1
        if i + 1 >= len(st) and not self.finished:
            raise ProtocolError(f'rate at {stamp_ns} ns requested before the next rate_input sample arrived')
        # drop what can never be needed again
        if i > 4096:
            del st[:i]
            del self._values[:i]
            i = 0
        self._i = i
        return self._values[i]
