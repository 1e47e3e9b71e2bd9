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

"""The live sensor's plain classes: members, epoch, pace, real-time factor, health."""

from mems_gyro_core import live_sensor as ls
import pytest


def test_triad_members_draw_per_axis_imperfections(r1_cfg):
    cfg = r1_cfg.with_values({'sensor.axes': 3, 'triad.mode_mismatch_std': 1e-3,
                              'triad.cross_stiffness_scale': [1.0, 2.0, 0.5], 'triad.seed': 7})
    a, b = ls.member_configs(cfg), ls.member_configs(cfg)
    assert [c.gyro for c in a] == [c.gyro for c in b]               # seeded
    assert len({c.gyro.mode_mismatch for c in a}) == 3
    k = [c.gyro.cross_stiffness_n_per_m for c in a]
    assert k[1] == pytest.approx(2.0 * r1_cfg.gyro.cross_stiffness_n_per_m)
    assert [c.noise.seed for c in a] == [1, 2, 3]
    plain = ls.member_configs(r1_cfg.with_values({'sensor.axes': 3}))
    assert all(c.gyro == r1_cfg.gyro for c in plain)                # no spread: nominal axes
    assert ls.member_configs(r1_cfg) == [r1_cfg]


def test_epoch_is_an_output_instant():
    assert ls.epoch_ns(0, 200.0) == 0
    assert ls.epoch_ns(1, 200.0) == 5_000_000
    assert ls.epoch_ns(1_700_000_000_123_456_789, 200.0) == 1_700_000_000_125_000_000
    assert ls.epoch_ns(123, 300.0) == 1_000_000_000                # 1/300 s: whole seconds


def test_settle_time_from_the_loop(r1_cfg):
    from mems_gyro_core.design import build_design
    d = build_design(r1_cfg)
    assert ls.settle_time_s([d]) == pytest.approx(8 * 3.18e-3, rel=0.05)
    assert ls.settle_time_s([d], 0.5) == 0.5


def test_meter_and_pacer_with_a_fake_clock():
    m = ls.RealTimeMeter(window_ns=10 ** 9)
    assert m.real_time_factor is None
    m.mark(0, 0)
    m.add_busy(100_000_000)
    m.mark(500_000_000, 2_000_000_000)
    assert m.real_time_factor == 4.0 and m.capacity == 20.0
    p = ls.WallPacer(start_wall_ns=10 ** 9, real_time_factor=2.0, tolerance_ns=10 ** 8)
    assert p.target_ns(2 * 10 ** 9) == 2 * 10 ** 9
    assert not p.behind(2 * 10 ** 9, 1_950_000_000) and p.behind(2 * 10 ** 9, 1_800_000_000)


def test_health_levels():
    h = ls.HealthInput(simulated_s=1.0, settle_s=0.025, started=True)
    assert ls.assess(h) == (ls.OK, 'settled')
    h.simulated_s = 0.01
    level, msg = ls.assess(h)
    assert level == ls.WARN and 'converging' in msg
    h = ls.HealthInput(simulated_s=1.0, settle_s=0.0, started=True, input_lagging=True,
                       rejected_now=2, behind=True, real_time_factor=7.5, target_factor=100.0,
                       lag_s=3.0)
    level, msg = ls.assess(h)
    assert level == ls.WARN and 'input late' in msg and '2 input(s) rejected' in msg
    assert 'cannot keep up: real-time factor 7.5 of 100' in msg
    h.stopped = 'the loop diverged'
    assert ls.assess(h)[0] == ls.ERROR
    assert ls.assess(ls.HealthInput(0.0, 0.0, started=False, waiting_for='/clock'))[1] == \
        'waiting for /clock'


def test_readme_has_gyro_sensors_topic_table():
    import os
    from mems_gyro_core import topics
    readme = open(os.path.join(os.path.dirname(__file__), '..', '..', '..', 'README.md'),
                  encoding='utf-8').read()
    assert topics.topics_markdown(topics.SENSOR_TOPICS) in readme
    assert topics.IMU_DATA_RAW in {t.name for t in topics.TOPICS}    # the add-on's too


@pytest.mark.parametrize('axes, misaligned', [(1, False), (1, True), (3, True)])
def test_scenario_rates_and_imu_samples_equal_the_stream_on_outer_rates(r1_cfg, axes,
                                                                        misaligned):
    """The scenario rates of a SensorLoop: np.outer of its axes and the profile, bit for bit."""
    import numpy as np

    from mems_gyro_core import fast_engine
    from mems_gyro_core.sensor_loop import SensorLoop
    over = {'sensor.axes': axes, 'noise.enabled': True, 'imu.rate_hz': 1000.0,
            'imu.mounting_rpy_rad': [0.01, -0.02, 0.03] if misaligned else [0.0] * 3,
            'imu.misalignment_rad': [1e-3, -2e-3, 3e-3, 4e-3, -5e-3, 6e-3] if misaligned
            else [0.0] * 6}
    cfg = r1_cfg.with_values(over)
    loop = SensorLoop(cfg)
    loop.start(0)
    table = fast_engine.RateTable(loop.designs[0])
    k0, k1 = 1_000, 70_000
    want = np.outer(loop.matrix[:, 2], table.rates(k0, k1))
    got = loop.rates(k0, k1)
    assert got.shape == want.shape
    assert (np.asarray(got).view(np.int64) == want.view(np.int64)).all()
    ref = fast_engine.LoopStream(loop.designs, imu_rate_hz=1000.0)
    n = 250_000
    chunks = loop.advance(round(n * loop.timebase.period_ns) - 1, n)
    imu = ref.advance(np.outer(loop.matrix[:, 2], table.rates(0, loop.stream.k))).imu
    assert loop.stream.k == n and len(chunks) == 1
    rate = np.asarray(imu.rate)
    want_w = rate.T if axes == 3 else np.column_stack([0.0 * rate[0], 0.0 * rate[0], rate[0]])
    assert np.array_equal(chunks[0].angular, want_w) and len(want_w) > 100
