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
The loop's Gaussian noise as the step objects draw it: one member, or M at once.

The compiled kernel draws the same normals from its own copy of each
member's PCG64 generator (:mod:`mems_gyro_core.normals`), so the chunk size and
the order of the draws here are part of the bit-equality contract.
"""

from __future__ import annotations

from typing import List, Sequence, Tuple

import numpy as np


NOISE_CHUNK_SAMPLES = 4096
NORMALS_PER_SAMPLE = 3  # position pick-off n, Brownian force w1, w2


class NoiseSource:
    """
    Seeded Gaussian draws, three per sample: [n_k, w1_k, w2_k].

    The stream is ``numpy.random.Generator(PCG64(seed)).standard_normal``'s,
    drawn in fixed chunks; the compiled kernel draws the same normals from
    its own copy of the generator (:mod:`mems_gyro_core.normals`).
    """

    __slots__ = ('_rng', '_buf', '_pos')

    def __init__(self, seed: int):
        self._rng = np.random.Generator(np.random.PCG64(seed))
        self._buf: List[float] = []
        self._pos = 0

    def take3(self) -> Tuple[float, float, float]:
        if self._pos >= len(self._buf):
            self._buf = self._rng.standard_normal(
                NORMALS_PER_SAMPLE * NOISE_CHUNK_SAMPLES).tolist()
            self._pos = 0
        p = self._pos
        self._pos = p + 3
        b = self._buf
        return b[p], b[p + 1], b[p + 2]


class EnsembleNoiseSource:
    """
    M :class:`NoiseSource` streams stepped together: take3 gives three (M,) arrays.

    Member i draws exactly what ``NoiseSource(seed_i)`` draws, in the same
    chunks, transposed so that sample p's draws are contiguous across members.
    """

    __slots__ = ('_rngs', '_buf', '_pos', '_raw')

    def __init__(self, sources: Sequence[NoiseSource]):
        self._rngs = [s._rng for s in sources]
        self._raw = np.empty((len(self._rngs), NORMALS_PER_SAMPLE * NOISE_CHUNK_SAMPLES))
        self._buf = np.empty((0, 3, len(self._rngs)))
        self._pos = 0

    @classmethod
    def from_seeds(cls, seeds: Sequence[int]) -> 'EnsembleNoiseSource':
        return cls([NoiseSource(s) for s in seeds])

    def take3(self):
        if self._pos >= len(self._buf):
            raw = self._raw
            for i, rng in enumerate(self._rngs):
                raw[i] = rng.standard_normal(NORMALS_PER_SAMPLE * NOISE_CHUNK_SAMPLES)
            m = len(self._rngs)
            self._buf = np.ascontiguousarray(
                raw.reshape(m, NOISE_CHUNK_SAMPLES, NORMALS_PER_SAMPLE).transpose(1, 2, 0))
            self._pos = 0
        t = self._buf[self._pos]
        self._pos += 1
        return t[0], t[1], t[2]
