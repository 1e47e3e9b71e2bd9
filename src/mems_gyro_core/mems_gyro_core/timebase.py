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
Sample index <-> ROS stamp, and the drive phase of a sample.

R1's sample period (823.6 ns at 64 samples per cycle) is not a whole number of
nanoseconds, so a stamp is always computed from the index, never by adding a
rounded period; the index is recovered from any loop stamp by rounding
(the period is hundreds of ns, the rounding error below one).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Tuple

import numpy as np

from .loop_math import interval_end


@dataclass(frozen=True)
class Timebase:
    samples_per_cycle: int
    drive_frequency_hz: float

    @property
    def sample_rate_hz(self) -> float:
        return self.samples_per_cycle * self.drive_frequency_hz

    @property
    def period_s(self) -> float:
        return 1.0 / self.sample_rate_hz

    def __post_init__(self) -> None:
        # called for every loop message of every node: the period is computed once (the same float)
        object.__setattr__(self, '_period_ns', 1e9 / self.sample_rate_hz)

    @property
    def period_ns(self) -> float:
        return self._period_ns

    def stamp_ns(self, k: int) -> int:
        return int(round(k * self._period_ns))

    def index_from_ns(self, ns: int) -> int:
        return int(round(ns / self._period_ns))

    def time_s(self, k: int) -> float:
        return k * self.period_s

    def samples_in(self, duration_s: float) -> int:
        """Loop samples in a run of ``duration_s`` (sample k covers [t_k, t_k+1))."""
        return int(math.floor(duration_s * self.sample_rate_hz + 1e-9))


@dataclass(frozen=True)
class OutputSchedule:
    """
    The exact instants of a decimated output stream and the loop samples each one averages.

    Output j (j = 1, 2, ...) is stamped exactly j / f_o and is the mean of the
    loop samples k with t_k in [(j - 1) / f_o, j / f_o): no jitter, whatever
    the ratio of the loop rate to the output rate (R1's 10 kHz estimates
    average 121 or 122 samples, its 200 Hz IMU output 6070 or 6071).
    """

    rate_hz: float
    samples_per_output: float  # loop rate / output rate, >= 1

    @classmethod
    def of(cls, timebase: 'Timebase', rate_hz: float) -> 'OutputSchedule':
        return cls(rate_hz, timebase.sample_rate_hz / rate_hz)

    def end(self, j: int) -> int:
        """First loop sample after output j."""
        return interval_end(j, self.samples_per_output)

    def stamp_ns(self, j: int) -> int:
        return int(round(j * (1e9 / self.rate_hz)))

    def stamps_ns(self, j: np.ndarray) -> np.ndarray:
        """
        ``stamp_ns`` of every output index in ``j``, as int64, the same integers.

        A Python call per output costs more than the kernel's own work at the
        estimates' 10 kHz; the product is the same IEEE double (``j`` < 2**53)
        and ``np.rint`` rounds half to even as ``round`` does. A stamp past
        int64 nanoseconds (292 years) raises OverflowError instead of wrapping.
        """
        x = np.rint(np.asarray(j, dtype=np.int64).astype(np.float64) * (1e9 / self.rate_hz))
        if x.size and not (np.abs(x) < 2.0 ** 63).all():
            raise OverflowError(f'output stamps past int64 nanoseconds at {self.rate_hz} Hz '
                                f'(index up to {int(np.max(j))})')
        return x.astype(np.int64)

    def outputs_in(self, samples: int) -> int:
        """How many outputs the first ``samples`` loop samples complete."""
        j = max(0, int(samples / self.samples_per_output) - 1)
        while self.end(j + 1) <= samples:
            j += 1
        return j


def phase_tables(samples_per_cycle: int,
                 advance_rad: float = 0.0) -> Tuple[List[float], List[float]]:
    """
    Tabulate cos and sin of the drive phase 2 pi p / N + advance, p = 0..N-1.

    The drive runs at exactly one cycle per N samples, so every periodic
    signal of the loop is a table lookup by ``k % N``: no per-sample trig, and
    the same floats in every process.
    """
    n = samples_per_cycle
    c = [math.cos(2.0 * math.pi * p / n + advance_rad) for p in range(n)]
    s = [math.sin(2.0 * math.pi * p / n + advance_rad) for p in range(n)]
    return c, s
