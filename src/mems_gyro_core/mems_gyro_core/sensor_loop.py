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
gyro_sensor's loop without ROS: motion input in, stamped IMU samples out, chunk by chunk.

:class:`SensorLoop` owns the compiled closed loop of every gyro
(``fast_engine.LoopStream``), the motion input (or the scenario profile)
and the sensor's epoch.  The node calls :meth:`SensorLoop.offer` for each
input message and :meth:`SensorLoop.advance` with the time it may simulate
to; everything it publishes comes back from ``advance`` as arrays.  No
per-sample Python: the rates of a chunk are one numpy evaluation, the loop
one kernel call.

Determinism: what a chunk computes depends only on the accepted samples and
on the sample range, and the kernel's state carries over chunk boundaries
exactly, so the output is the same however the node's work is cut (tests
compare it with ``fast_engine.run`` on the same held profile).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, List, Optional, Tuple

import numpy as np

from . import imu_noise
from .live_sensor import axis_names, end_sample, epoch_ns, member_designs, settle_time_s
from .motion_input import LoopStamps, MotionInput, projection
from .params import GyroConfig


@dataclass
class ImuChunk:
    """IMU samples completed in one advance: stamps (absolute ns), angular velocity (n, 3)."""

    stamps_ns: np.ndarray
    angular: np.ndarray


class SensorLoop:
    """The sensor's gyros, their motion input and their time origin."""

    def __init__(self, cfg: GyroConfig, designs=None):
        from .fast_engine import LoopStream, RateTable   # numba: imported when a sensor is built
        self.cfg = cfg
        self.designs = designs if designs is not None else member_designs(cfg)
        self.axes = cfg.sensor.axes
        self.names = axis_names(self.axes)
        self.stream = LoopStream(self.designs, imu_rate_hz=cfg.imu.rate_hz)
        # compile (or load) the kernel now, on a throwaway stream: not on the clock's time
        LoopStream(self.designs, imu_rate_hz=cfg.imu.rate_hz).advance(
            np.zeros((len(self.designs), 64)))
        self.timebase = self.stream.timebase
        self._stamps = LoopStamps(self.timebase.period_ns)
        im = cfg.imu
        self.matrix = projection(im.misalignment_rad, im.mounting_rpy_rad, self.axes)
        sc = cfg.sensor
        self.scenario = sc.source == 'scenario'
        self.motion: Optional[MotionInput] = None
        if self.scenario:
            self._table = RateTable(self.designs[0])
        else:
            self.motion = MotionInput(self.matrix, sc.interpolation,
                                      int(round(sc.input_timeout_s * 1e9)),
                                      int(round(sc.future_tolerance_s * 1e9)), sc.input_frame_id)
        self.epoch: Optional[int] = None
        self.end_k = end_sample(self.timebase, sc.duration_s) if sc.duration_s > 0.0 else None
        self.settle_s = settle_time_s(self.designs, sc.settle_time_s)
        self.last_rate = np.full(len(self.designs), np.nan)
        self.last_quadrature = np.full(len(self.designs), np.nan)
        self.imu_count = 0
        self.temperature = None
        self._early_temperatures: List[Tuple[int, float]] = []
        if cfg.sensor.temperature_topic:
            from .temperature import StampedTemperature
            plant = self.stream.temperature_sources()[0]
            lo, hi = cfg.device.temperature.min_degc, cfg.device.temperature.max_degc
            self.temperature = StampedTemperature(self.timebase.period_ns, plant.temperature,
                                                  (lo, hi))
            for p in self.stream.temperature_sources():
                p.temperature = self.temperature

    # -- time ---------------------------------------------------------------------
    def start(self, first_ns: int) -> None:
        """Fix the epoch at the first output instant at or after ``first_ns`` (absolute)."""
        if self.epoch is None:
            self.epoch = epoch_ns(first_ns, self.cfg.imu.rate_hz)
            for stamp, value in self._early_temperatures:
                self.temperature.push(max(0, stamp - self.epoch), value)
            self._early_temperatures = []

    @property
    def simulated_ns(self) -> int:
        """Return the simulated time done, from the epoch (the start of loop sample k)."""
        return int(round(self.stream.k * self.timebase.period_ns))

    @property
    def done(self) -> bool:
        return self.end_k is not None and self.stream.k >= self.end_k

    def known_until(self, now_rel_ns: int) -> Optional[int]:
        """How far the loop may go (ns from the epoch) at clock ``now_rel_ns``."""
        if self.scenario:
            return now_rel_ns
        k = self.motion.known_until(now_rel_ns)
        return None if k is None else min(k, now_rel_ns)

    # -- input ----------------------------------------------------------------------
    def offer(self, stamp_ns: int, w, now_ns: Optional[int], frame_id: str = '') -> Optional[str]:
        """Offer a motion sample (absolute stamp and clock): None if accepted, else the reason."""
        first = self.epoch is None
        if first:
            self.start(stamp_ns)
        now = stamp_ns if now_ns is None else now_ns
        why = self.motion.offer(stamp_ns - self.epoch, w, now - self.epoch, frame_id)
        if first and why is not None:
            self.epoch = None            # the epoch comes from the first accepted sample
        return why

    def offer_temperature(self, stamp_ns: int, value_degc: float) -> Optional[str]:
        """
        Offer a device temperature (absolute stamp): None if held, else the reason.

        It holds from its stamp on, for the update instants the loop has not
        simulated yet; one that comes before the epoch is fixed (the first
        motion input) waits for it, and one stamped before the epoch holds from
        the start.
        """
        if self.temperature is None:
            return 'no sensor.temperature_topic configured'
        if self.epoch is None:
            why = self.temperature.check(value_degc)
            if why is None:
                self._early_temperatures.append((int(stamp_ns), float(value_degc)))
            return why
        return self.temperature.push(max(0, stamp_ns - self.epoch), value_degc)

    def rates(self, k0: int, k1: int) -> np.ndarray:
        """(M, n) true rate along each gyro's sensed axis at loop samples k0..k1-1."""
        if self.scenario:
            r = self._table.rates(k0, k1)
            m = self.matrix
            if m.shape[0] == 1 and m[0, 2] == 1.0:    # an aligned single gyro: r * 1.0 is r
                return r[None, :]
            # np.outer's products, laid out sample-major: the kernel's layout, so
            # LoopStream.advance takes the transposed view without a copy
            out = np.empty((len(r), m.shape[0]))
            for i in range(m.shape[0]):
                np.multiply(m[i, 2], r, out=out[:, i])
            return out.T
        return self.motion.values_at(self._stamps.stamps(k0, k1))

    # -- the loop ---------------------------------------------------------------------
    def advance(self, target_ns: int, max_samples: int,
                on_kernel: Optional[Callable[[], None]] = None) -> List[ImuChunk]:
        """
        Simulate the loop samples stamped at or before ``target_ns`` (from the epoch).

        At most ``max_samples`` of them; returns the IMU samples completed.
        ``on_kernel``: called just before the compiled kernel starts (if it does).
        """
        k0 = self.stream.k
        k1 = self._stamps.last_at_or_before(int(target_ns)) + 1
        if self.end_k is not None:
            k1 = min(k1, self.end_k)
        k1 = min(k1, k0 + max_samples)
        if k1 <= k0:
            return []
        out = self.stream.advance(self.rates(k0, k1), on_kernel=on_kernel)
        if self.motion is not None:
            self.motion.commit(self._stamps.stamps(k1 - 1, k1)[0])
        est = out.estimates
        if len(est.stamps_ns):
            self.last_rate = np.asarray(est.rate)[:, -1].copy()
            self.last_quadrature = np.asarray(est.quadrature)[:, -1].copy()
        imu = out.imu
        n = len(imu.stamps_ns)
        if not n:
            return []
        rate = np.asarray(imu.rate)
        if not np.isfinite(rate).all():
            raise FloatingPointError('the loop diverged: a non-finite rate estimate')
        angular = np.zeros((n, 3))
        if self.axes == 3:
            angular[:] = rate.T
        else:
            angular[:, 2] = rate[0]
        self.imu_count += n
        return [ImuChunk(np.asarray(imu.stamps_ns, dtype=np.int64) + self.epoch, angular)]

    # -- what imu/data_raw says about its noise ----------------------------------------
    def variances(self) -> List[float]:
        """
        angular_velocity_covariance diagonal (x, y, z) [(rad/s)^2] of one imu/data_raw sample.

        Each gyro's analytic variance of the mean over 1 / imu.rate_hz
        (:func:`imu_noise.output_variance`; 0 with noise.enabled false); a
        single gyro's x and y carry imu.unmeasured_axis_variance.
        """
        return imu_noise.angular_velocity_variances(self.designs,
                                                    self.cfg.imu.unmeasured_axis_variance)
