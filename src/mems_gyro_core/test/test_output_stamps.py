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


"""The vector output stamps are the scalar ones: every output of every stream keeps its instant."""

from hypothesis import given, settings, strategies as st
from mems_gyro_core.timebase import OutputSchedule
import numpy as np
import pytest


#: the longest run a stamp can describe: builtin_interfaces/Time's int32 seconds
MAX_S = 2 ** 31 - 1


@settings(max_examples=200, deadline=None)
@given(rate=st.one_of(st.sampled_from([10_000.0, 1000.0, 200.0, 3.0, 1.214e6 / 7.0]),
                      st.floats(min_value=0.01, max_value=2e6, allow_nan=False)),
       at=st.floats(min_value=0.0, max_value=1.0), n=st.integers(min_value=1, max_value=300))
def test_stamps_ns_equals_stamp_ns_for_every_index(rate, at, n):
    sched = OutputSchedule(rate, 1.0)
    last = int(MAX_S * rate)              # the last output within int32 seconds
    j0 = max(0, min(int(at * last), last - n))
    j = np.arange(j0, j0 + n, dtype=np.int64)
    got = sched.stamps_ns(j)
    assert got.dtype == np.int64
    assert got.tolist() == [sched.stamp_ns(int(i)) for i in j]


def test_stamps_ns_rounds_halves_to_even_as_round_does():
    # 0.5 ns steps: j * 0.5 lands on halves, where the rounding rule shows
    sched = OutputSchedule(2e9, 1.0)
    j = np.arange(0, 41, dtype=np.int64)
    assert sched.stamps_ns(j).tolist() == [round(i * 0.5) for i in range(41)]
    assert sched.stamps_ns(j)[1:6].tolist() == [0, 1, 2, 2, 2]


def test_a_stamp_past_int64_nanoseconds_is_refused_not_wrapped():
    sched = OutputSchedule(1.0, 1.0)
    assert sched.stamps_ns(np.array([9_223_372_035]))[0] == sched.stamp_ns(9_223_372_035)
    with pytest.raises(OverflowError, match='past int64 nanoseconds'):
        sched.stamps_ns(np.array([9_223_372_035, 9_223_372_037]))
