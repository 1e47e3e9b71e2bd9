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
The compiled loop as a stream: M gyros advanced chunk by chunk, what ``gyro_sensor`` runs.

A live sensor does not know its whole rate record in advance: it hands the
kernel each member's true rate for the next loop samples and publishes the
outputs they complete.  :class:`LoopStream` keeps the lanes' state between
calls; its numbers equal the plain engine's for the same per-sample rates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence

import numpy as np

from .design import build_design, LoopDesign
from .kernel import A_CONV_Q, A_CONV_R, A_QUAD, A_RATE, B_QUAD, B_RATE, K_JA, K_JB, N_A, N_B
from .lane_arrays import LaneArrays
from .loop_errors import InputError
from .members import check_members

#: loop samples per kernel call of a stream (bounds the rate and output buffers)
CHUNK_SAMPLES = 1 << 16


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

    def advance(self, rates: np.ndarray, temperature_degc=None,
                on_kernel: Optional[Callable[[], None]] = None) -> ChunkOutput:
        """
        Run loop samples k..k+n-1 with ``rates`` (M, n) [rad/s]; the outputs they complete.

        ``temperature_degc`` (a scalar or one per member, with a temperature
        input configured) is held from sample k on, in place of the profile:
        what ``SensePlant.set_temperature`` does in the plain engine.
        ``on_kernel``: called just before each call of the compiled kernel.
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
            na, nb = a.advance(self.k, nk, 0, a.members, a.sched, r, out_a, out_b,
                               on_kernel=on_kernel)
            parts_a.append(out_a[:na])
            parts_b.append(out_b[:nb])
            self.k += nk
        return ChunkOutput(_outputs(a, parts_a, j_a0, a.outputs, True),
                           _outputs(a, parts_b, j_b0, a.imu_outputs, False))


def _outputs(a: LaneArrays, parts, j0: int, schedule, estimates: bool) -> Outputs:
    o = np.concatenate(parts) if parts else np.empty((0, N_A if estimates else N_B, a.members))
    index = np.arange(j0 + 1, j0 + 1 + len(o), dtype=np.int64)
    stamps = schedule.stamps_ns(index)
    if estimates:
        return Outputs(index, stamps, o[:, A_RATE, :].T.copy(), o[:, A_QUAD, :].T.copy(),
                       o[:, A_CONV_R, :].T.copy(), o[:, A_CONV_Q, :].T.copy())
    return Outputs(index, stamps, o[:, B_RATE, :].T.copy(), o[:, B_QUAD, :].T.copy())
