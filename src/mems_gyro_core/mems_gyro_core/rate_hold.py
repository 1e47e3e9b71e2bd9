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
The rate input as the plant holds it: each scenario sample until the next one's stamp.

It checks the scenario's stream (increasing stamps from 0, finite values) and
makes the plant wait rather than guess a rate it does not have; the compiled
runners' :class:`mems_gyro_core.rate_table.RateTable` gives the same floats by chunks.
"""

from __future__ import annotations

import math
from typing import List

from .loop_errors import InputError, ProtocolError


class RateHold:
    """
    The rate input the plant holds: each scenario sample until the next one's stamp.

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
            raise ProtocolError(f'rate_input stamp {stamp_ns} ns not after the previous '
                                f'{self._stamps[-1]} ns (duplicate or reordered: is a second '
                                'scenario running on this namespace?)')
        if not math.isfinite(value):
            raise InputError(f'non-finite rate_input at {stamp_ns} ns: {value}')
        if not self._stamps and stamp_ns != 0:
            raise ProtocolError(f'the first rate_input sample is stamped {stamp_ns} ns; '
                                'it must start at 0')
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
            raise ProtocolError(f'rate at {stamp_ns} ns requested before the next rate_input '
                                'sample arrived')
        # drop what can never be needed again
        if i > 4096:
            del st[:i]
            del self._values[:i]
            i = 0
        self._i = i
        return self._values[i]
