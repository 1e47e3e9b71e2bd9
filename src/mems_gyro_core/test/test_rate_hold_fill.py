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
RateTable's segment fill against the per-sample hold it replaced (issue 9): the same bits.

The fill finds each held segment's first and last sample once; the oracle
here is the former per-sample loop (rounding every sample's time), so any
sample the two place in different segments shows up as a mismatch.
"""

from hypothesis import given, HealthCheck, settings, strategies as st
from mems_gyro_core import fast_engine, rate_table
import numpy as np


def hold_per_sample(k0, period_ns, stamps, values, out):
    """Fill ``out`` as RateTable did before issue 9: round each sample's time, walk the stamps."""
    j = 0
    for i in range(out.shape[0]):
        ts = np.int64(np.rint((k0 + i) * period_ns))
        while j + 1 < len(stamps) and stamps[j + 1] <= ts:
            j += 1
        out[i] = values[j]


def hold(k0, period_ns, stamps, values, out):
    rate_table._hold(k0, period_ns, stamps, values, values.view(np.int64), out)


def both(k0, period_ns, stamps, n, repeat=1):
    stamps = np.asarray(stamps, dtype=np.int64)
    # one value per segment (a shift shows), or runs of ``repeat`` equal values (held as one)
    values = np.floor(np.arange(len(stamps)) / repeat) + 1.0
    want, got = np.full(n, np.nan), np.full(n, np.nan)
    hold_per_sample(k0, period_ns, stamps, values, want)
    hold(k0, period_ns, stamps, values, got)
    return want, got


def assert_same(k0, period_ns, stamps, n, repeat=1):
    want, got = both(k0, period_ns, stamps, n, repeat)
    np.testing.assert_array_equal(got.view(np.uint64), want.view(np.uint64))


@st.composite
def profiles(draw):
    """Draw a chunk (k0, n, period) and increasing stamps around it, some on sample times."""
    period_ns = 1e9 / draw(st.floats(1e3, 2e6))
    k0 = draw(st.one_of(st.just(0), st.integers(0, 10 ** 9)))
    n = draw(st.integers(0, 600))
    t0 = int(np.rint(k0 * period_ns))
    span = max(1, int(np.rint((k0 + n) * period_ns)) - t0)
    on_samples = draw(st.lists(st.integers(-3, n + 3), max_size=40))
    stamps = {int(np.rint((k0 + k) * period_ns)) for k in on_samples if k0 + k >= 0}
    stamps |= set(draw(st.lists(st.integers(t0 - span // 4 - 1, t0 + span + span // 4 + 1),
                                max_size=60)))
    for near in draw(st.lists(st.integers(-3, n + 3), max_size=20)):  # one ns either side
        t = int(np.rint((k0 + near) * period_ns))
        stamps |= {t - 1, t + 1}
    if draw(st.booleans()):        # RateTable's case: the first stamp at or before the chunk
        stamps.add(t0 - draw(st.integers(0, 3 * int(period_ns) + 1)))
    stamps = sorted(stamps) or [t0]
    return k0, period_ns, stamps, n


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(profiles(), st.integers(1, 7))
def test_segment_fill_equals_the_per_sample_hold(profile, repeat):
    assert_same(*profile, repeat=repeat)


def test_boundaries_on_sample_instants_before_and_after_the_stamps():
    p = 1e9 / 120000.0                                   # 8333.33 ns: stamps round both ways
    for k0, r in ((0, 1), (1, 1), (7, 2), (123456789, 1), (123456789, 3)):
        t = [int(np.rint((k0 + k) * p)) for k in range(40)]
        assert_same(k0, p, [t[0], t[3], t[4], t[5], t[20]], 40, r)        # on sample instants
        assert_same(k0, p, [t[2] + 1, t[9] - 1, t[9], t[9] + 1], 40, r)   # before the first
        assert_same(k0, p, [t[0] - 5000, t[1]], 40, r)                  # profile shorter
        assert_same(k0, p, [t[0] - 1] + list(range(t[0], t[39] + 5000, 977)), 40, r)  # dense
        assert_same(k0, p, [t[0] - 1, t[39] + 10 ** 6], 40, r)          # profile longer


def test_one_held_value_is_one_fill_with_the_same_bits():
    p = 1e9 / 120000.0
    t = [int(np.rint(k * p)) for k in range(400)]
    stamps = np.array([t[0] - 1] + t[7:400:11], dtype=np.int64)
    for values in (np.full(len(stamps), 0.0872664625997), np.full(len(stamps), -0.0),
                   np.where(np.arange(len(stamps)) % 2, -0.0, 0.0),   # equal floats, not bits
                   np.r_[np.full(len(stamps) - 1, 1.5), 2.5]):       # the last one differs
        want, got = np.full(380, np.nan), np.full(380, np.nan)
        hold_per_sample(3, p, stamps, values, want)
        hold(3, p, stamps, values, got)
        np.testing.assert_array_equal(got.view(np.uint64), want.view(np.uint64))
    mixed = np.full(380, np.nan)
    hold(3, p, stamps, np.where(np.arange(len(stamps)) % 2, -0.0, 0.0), mixed)
    assert np.signbit(mixed).any() and not np.signbit(mixed).all()


def test_rate_table_chunks_mid_segment_equal_one_chunk(r1_cfg):
    # chunks that start mid-segment (k0 > 0) give the same rates as one chunk over the span
    from mems_gyro_core.design import build_design
    cfg = r1_cfg.with_values({'scenario.components': ['step', 'sine'],
                              'scenario.step.time_s': 0.0005,
                              'scenario.sample_rate_hz': 33333.0})
    table = fast_engine.RateTable(build_design(cfg))
    whole = table.rates(0, 20000)
    parts = np.concatenate([table.rates(k0, min(20000, k0 + 1777))
                            for k0 in range(0, 20000, 1777)])
    np.testing.assert_array_equal(parts.view(np.uint64), whole.view(np.uint64))
    assert len(np.unique(whole)) > 100
