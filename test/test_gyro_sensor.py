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

"""gyro_sensor as a robot's gyro: motion topics with their own /clock in, imu/data_raw out.

Each test starts the real executable (``ros2 run mems_gyro_nodes
gyro_sensor``) on its own domain and plays the simulator from the probe.
"""

import math
import re
import textwrap
import time

from graph_cases import R1
import numpy as np
import pytest
from sensor_cases import DEG, engine_imu, MS, profile, Q_TRUE, sensor_args, SensorDriver

QUIET = {'noise.enabled': False}
PRECONVERGED = {'addon.initial_quadrature_rad_s': Q_TRUE}


@pytest.mark.parametrize('kind, t0', [('twist', 0), ('odometry', 1_700_000_000_002_000_000)])
def test_motion_topic_with_its_own_clock_equals_the_engine(graph, probe, kind, t0):
    over = {'sensor.source': kind, 'sensor.duration_s': 0.3, 'sensor.input_timeout_s': 1.0,
            'sensor.input_frame_id': 'base_link'}
    drv = SensorDriver(probe, kind)
    node = graph.start_node('gyro_sensor', args=sensor_args(over))
    drv.wait_ready(node)
    samples = profile(t0, 32)                       # 100 Hz, 0 .. 0.31 s (past the end)
    drv.send(samples)
    r = drv.wait_exit(node)
    assert r.returncode == 0, node.output()
    from mems_gyro_core.params import load_config
    cfg = load_config(R1, overrides=over)
    epoch = -(-t0 // (5 * MS)) * 5 * MS               # the first 200 Hz instant at or after t0
    stamps, w = drv.imu_pairs()
    want_stamps, want_rate = engine_imu(cfg, [(s, v) for s, v in samples], epoch)
    # one message per output instant, stamped exactly j / 200 Hz, bit-equal to the engine
    assert len(stamps) == len(want_stamps) == 60
    assert np.array_equal(stamps, want_stamps)
    assert np.array_equal(np.diff(stamps), np.full(len(stamps) - 1, 5 * MS))
    assert (stamps - epoch)[0] == 5 * MS
    assert np.array_equal(w[:, 2], want_rate)
    assert not w[:, :2].any()                          # a z gyro: x and y report 0
    # and it reads the robot's yaw rate (0.5 rad/s after the step, a 7 Hz wobble on it): the
    # mean of the last 5 outputs against the input, within what the 50 Hz loop lags behind a
    # 7 Hz wobble of 0.05 rad/s held at 100 Hz (about 0.02 rad/s) and its noise (0.004 a sample)
    held = [v[2] for s, v in samples if s - t0 >= 0.27e9]
    assert w[-5:, 2].mean() == pytest.approx(np.mean(held), abs=0.04)
    assert np.mean(held) > 0.45


def test_every_rep145_field(graph, probe):
    from sensor_msgs.msg import Imu
    over = {'sensor.source': 'twist', 'sensor.duration_s': 0.1, 'imu.rate_hz': 1000.0,
            'imu.frame_id': 'gyro_imu_link'}
    drv = SensorDriver(probe, 'twist')
    node = graph.start_node('gyro_sensor', args=sensor_args(over))
    drv.wait_ready(node)
    drv.send(profile(0, 12))
    assert drv.wait_exit(node).returncode == 0, node.output()
    from mems_gyro_core.params import load_config
    from mems_gyro_core.sensor_loop import SensorLoop
    var = SensorLoop(load_config(R1, overrides=over)).variances()
    from mems_gyro_core import imu_noise
    from mems_gyro_core.design import build_design
    own = imu_noise.output_variance(build_design(load_config(R1)), 1000.0)[0]
    assert var == [1.0e6, 1.0e6, own] and 1e-6 < own < 1e-3
    assert len(drv.imu) == 100                       # 1 ms apart over 0.1 s
    for m in drv.imu:
        assert isinstance(m, Imu)
        assert m.header.frame_id == 'gyro_imu_link'
        assert m.orientation_covariance[0] == -1.0 and not any(m.orientation_covariance[1:])
        assert m.linear_acceleration_covariance[0] == -1.0
        assert not any(m.linear_acceleration_covariance[1:])
        assert list(m.angular_velocity_covariance) == [var[0], 0, 0, 0, var[1], 0, 0, 0, var[2]]
        assert (m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w) == \
            (0.0, 0.0, 0.0, 1.0)
        assert (m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z) == \
            (0.0, 0.0, 0.0)
    names = dict(probe.node.get_topic_names_and_types())
    assert names['/imu/data_raw'] == ['sensor_msgs/msg/Imu']
    assert names['/diagnostics'] == ['diagnostic_msgs/msg/DiagnosticArray']


def test_triad_under_rotation_about_x_reads_the_misalignment(graph, probe):
    mis = [0.004, -0.003, 0.01, 0.002, -0.02, 0.006]   # m_xy, m_xz, m_yx, m_yz, m_zx, m_zy
    over = {**QUIET, **PRECONVERGED, 'sensor.source': 'twist', 'sensor.axes': 3,
            'sensor.duration_s': 0.2, 'imu.misalignment_rad': mis,
            'triad.mode_mismatch_std': 1e-4, 'triad.cross_stiffness_rel_std': 0.3,
            'triad.seed': 3}
    omega = 1.0                                         # rad/s about x
    drv = SensorDriver(probe, 'twist')
    node = graph.start_node('gyro_sensor', args=sensor_args(over))
    drv.wait_ready(node)
    drv.send([(i * 10 * MS, (omega, 0.0, 0.0)) for i in range(22)])
    assert drv.wait_exit(node).returncode == 0, node.output()
    _, w = drv.imu_pairs()
    steady = w[-10:].mean(axis=0)                       # after 0.15 s: settled
    a = np.array([[1.0, mis[0], mis[1]], [mis[2], 1.0, mis[3]], [mis[4], mis[5], 1.0]])
    predicted = omega * a[:, 0] / np.linalg.norm(a, axis=1)
    # tolerance: the loop's steady gain error (below 1e-5, model_spec F5) and what is left of
    # the quadrature transient after 0.15 s, each axis with its own k_xy
    assert steady == pytest.approx(predicted, abs=2e-4 * omega)
    assert abs(steady[1]) > 5e-3 and abs(steady[2]) > 1e-2    # cross-axis readings are real
    axes = drv.statuses(': axis y')
    assert axes and float(axes[-1][2]['rate_rad_s']) == pytest.approx(predicted[1], abs=1e-3)


def test_nan_late_and_out_of_order_inputs_are_rejected_counted_and_never_integrated(graph,
                                                                                    probe):
    over = {'sensor.source': 'twist', 'sensor.duration_s': 0.3, 'sensor.input_timeout_s': 0.05}
    drv = SensorDriver(probe, 'twist')
    node = graph.start_node('gyro_sensor', args=sensor_args(over))
    drv.wait_ready(node)
    good = profile(0, 32)
    first, rest = good[:11], good[21:]                  # 0 .. 0.1 s, then 0.21 .. 0.3 s
    # the input first, then its clock: so the clock never runs ahead of input that is on its way
    # (a race the test would lose on a loaded machine, and the node would rightly call late)
    drv.send(first[:6], clock_after=False)
    drv.send([(55 * MS, (0.0, float('nan'), 0.3))], clock_after=False)     # a NaN
    drv.send(first[6:], clock_after=False)
    drv.send([(20 * MS, (0.0, 0.0, 9.0))], clock_after=False)   # out of order: before 0.1 s
    assert drv.spin_until(lambda: drv.counted('inputs_accepted') == 11 and
                          drv.counted('inputs_rejected') == 2, 30), node.output()
    drv.tick_clock(100 * MS)
    # the 19th output (0.095 s) is out once the node has simulated up to the input's end
    assert drv.spin_until(lambda: len(drv.imu) >= 19, 30), node.output()
    drv.tick_clock(250 * MS)                            # the input stops; the clock goes on
    # the node holds the last value up to the clock less the timeout: 0.2 s
    assert drv.spin_until(lambda: len(drv.imu) >= 40, 30), node.output()
    drv.send([(150 * MS, (0.0, 0.0, 9.0))], clock_after=False)  # late: the loop is past 0.15 s
    drv.send(rest, clock_after=False)
    assert drv.spin_until(lambda: drv.counted('inputs_accepted') == 22 and
                          drv.counted('inputs_rejected_late') == 1, 30), node.output()
    drv.tick_clock(rest[-1][0])
    assert drv.wait_exit(node).returncode == 0, node.output()
    g = drv.statuses()[-1][2]
    assert (g['inputs_rejected_non_finite'], g['inputs_rejected_out_of_order'],
            g['inputs_rejected_late']) == ('1', '1', '1')
    assert g['inputs_accepted'] == str(len(first) + len(rest))
    assert float(g['input_held_s']) > 0.09
    levels = [lv for lv, msg, _ in drv.statuses() if 'input late' in msg or 'rejected' in msg]
    assert levels and all(lv == b'\x01' for lv in levels)   # WARN
    from mems_gyro_core.params import load_config
    stamps, w = drv.imu_pairs()
    want_stamps, want = engine_imu(load_config(R1, overrides=over), first + rest, 0)
    assert np.array_equal(stamps, want_stamps) and np.array_equal(w[:, 2], want)
    out = node.output()
    assert 'non_finite' in out and 'out_of_order' in out and 'late' in out


def test_wall_clock_mode_reports_its_real_time_factor(graph, probe):
    over = {'sensor.duration_s': 2.0, 'sensor.diagnostics_period_s': 0.25, 'wait_for_observers': 1}
    drv = SensorDriver(probe, 'scenario')
    node = graph.start_node('gyro_sensor', args=sensor_args(over, sim_time=False))
    r = drv.wait_exit(node, 60)
    assert r.returncode == 0, node.output()
    st = drv.statuses()
    rtf = [float(v['real_time_factor']) for _, _, v in st if v['real_time_factor'] != 'nan']
    assert rtf and 0.8 < float(np.median(rtf)) < 1.2
    assert any(lv == b'\x00' and msg == 'settled' for lv, msg, _ in st)
    assert all(v['mode'] == 'wall_clock' for _, _, v in st)
    # paced at real time, the kernel thread mostly waits for the clock
    busy = [float(v['kernel_thread_busy']) for _, _, v in st if v['kernel_thread_busy'] != 'nan']
    assert busy and 0.0 < busy[-1] < 0.5
    stamps, w = drv.imu_pairs()
    assert len(stamps) == 400 and np.array_equal(np.diff(stamps), np.full(len(stamps) - 1,
                                                                          5 * MS))
    assert w[-20:, 2].mean() == pytest.approx(5.0 * DEG, abs=0.02)    # R1's 5 deg/s step


def test_a_node_asked_to_run_faster_than_it_can_says_so_and_drops_nothing(graph, probe):
    over = {'sensor.duration_s': 60.0, 'sensor.real_time_factor': 1000.0,
            'wait_for_observers': 1, 'sensor.diagnostics_period_s': 0.25, 'imu.rate_hz': 50.0}
    drv = SensorDriver(probe, 'scenario')
    node = graph.start_node('gyro_sensor', args=sensor_args(over, sim_time=False))
    r = drv.wait_exit(node, 120)
    assert r.returncode == 0, node.output()
    assert 'cannot keep up: achieved real-time factor' in node.output()
    # flat out, the kernel thread computes most of the time, and the done line says how much
    done = re.search(r'kernel thread busy ([\d.]+) of its run', node.output())
    assert done and 0.3 < float(done.group(1)) <= 1.0
    warned = [(msg, v) for lv, msg, v in drv.statuses() if 'cannot keep up' in msg]
    assert warned and all(float(v['lag_s']) > 1.0 for _, v in warned)
    rtf = [float(v['real_time_factor']) for _, v in warned if v['real_time_factor'] != 'nan']
    assert rtf and max(rtf) < 1000.0
    stamps, _ = drv.imu_pairs()
    assert len(stamps) == 3000 and np.array_equal(np.diff(stamps), np.full(2999, 20 * MS))


def test_r1_params_file_runs_as_a_live_sensor(graph, probe):
    drv = SensorDriver(probe, 'scenario')
    node = graph.start_node('gyro_sensor', args=['--ros-args', '--params-file', R1])
    assert probe.spin_until(lambda: len(drv.imu) >= 50 and drv.statuses(), 60), node.output()
    r = node.stop()
    assert r.returncode in (0, 130), r.output
    assert math.isfinite(drv.imu[-1].angular_velocity.z)


def test_bad_parameters_stop_gyro_sensor_with_the_key(graph, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(textwrap.dedent("""
        /**:
          ros__parameters:
            imu:
              misalignment_rad: [0.0, 0.0]
    """))
    p = graph.start_node('gyro_sensor', args=['--ros-args', '--params-file', R1,
                                              '--params-file', str(bad)])
    r = p.wait(60)
    assert r.returncode == 2 and 'imu.misalignment_rad: expected 6 values, got 2' in r.output
    p = graph.start_node('gyro_sensor', args=['--ros-args', '--params-file', R1, '-p',
                                              'sensor.real_time_factor:=5.0', '-p',
                                              'use_sim_time:=true'])
    r = p.wait(60)
    assert r.returncode == 2 and 'sensor.real_time_factor' in r.output
    p = graph.start_node('gyro_sensor', args=['--ros-args', '--params-file', R1, '-p',
                                              'sensor.kernel_cpu:=1023'])
    r = p.wait(60)
    assert r.returncode == 2 and 'sensor.kernel_cpu = 1023: not a core' in r.output


def test_record_an_imu_data_raw_run(graph, probe, tmp_path):
    from mems_gyro_tools import bag_io
    from mems_gyro_tools.allan_cli import read_imu
    bag = tmp_path / 'imu_run'
    rec = graph.start_node('record', package='mems_gyro_tools',
                           args=['/imu/data_raw', '/diagnostics', '-o', str(bag), '-q'])
    drv = SensorDriver(probe, 'twist')
    node = graph.start_node('gyro_sensor', args=sensor_args({'sensor.source': 'twist',
                                                             'sensor.duration_s': 0.3}))
    drv.wait_ready(node)
    assert probe.spin_until(lambda: probe.node.count_subscribers('/imu/data_raw') >= 2, 30), \
        rec.output()
    probe.spin_for(1.5)                                 # the recorder's discovery period
    drv.send(profile(0, 32))
    assert drv.wait_exit(node).returncode == 0, node.output()
    probe.spin_for(1.0)
    assert rec.stop().returncode == 0, rec.output()
    summary = bag_io.bag_summary(bag)
    assert summary['/imu/data_raw'] == ('sensor_msgs/msg/Imu', len(drv.imu))
    assert summary['/diagnostics'][0] == 'diagnostic_msgs/msg/DiagnosticArray'
    topic, stamps, w = read_imu(str(bag))
    sent_stamps, sent_w = drv.imu_pairs()
    assert topic == '/imu/data_raw'
    assert np.array_equal(stamps, sent_stamps) and np.array_equal(w, sent_w)


def test_the_four_process_graph_publishes_the_same_imu_data_raw(graph, make_probe):
    """The add-on's imu/data_raw equals gyro_sensor's for the same parameters and profile."""
    from graph_cases import collect, KEEP_ALL, start_graph, wait_all
    from sensor_msgs.msg import Imu
    # the graph runs through the first sample at or after 0.05 s too, as gyro_sensor does
    over = {'duration_s': 0.0500013, 'sensor.duration_s': 0.05}
    p = make_probe(name='graph_probe')
    collect(p)                                          # the observers the graph waits for
    from_graph = p.subscribe(Imu, 'imu/data_raw', KEEP_ALL)
    procs = start_graph(graph, over)
    assert p.spin_until(lambda: all(q.returncode is not None for q in procs), 180), graph.report()
    p.spin_for(0.5)
    assert [r.returncode for r in wait_all(procs, 10)] == [0, 0, 0, 0], graph.report()
    from_graph = list(from_graph)                       # what came before gyro_sensor starts
    drv = SensorDriver(p, 'scenario')
    node = graph.start_node('gyro_sensor', args=sensor_args(over))
    drv.wait_ready(node)
    for _ in range(20):                                 # the clock at 0 until surely seen: the
        drv.tick_clock(0)                               # epoch is the first clock received
        drv.probe.spin_for(0.05)
    for j in range(1, 12):                              # a simulator's clock, 5 ms steps
        drv.tick_clock(j * 5 * MS)
        drv.probe.spin_for(0.02)
    assert drv.wait_exit(node).returncode == 0, node.output()
    assert len(from_graph) == len(drv.imu) == 10
    for a, b in zip(from_graph, drv.imu):
        assert a.header == b.header
        assert (a.angular_velocity.x, a.angular_velocity.y, a.angular_velocity.z) == \
            (b.angular_velocity.x, b.angular_velocity.y, b.angular_velocity.z)
        assert list(a.angular_velocity_covariance) == list(b.angular_velocity_covariance)
        assert list(a.orientation_covariance) == list(b.orientation_covariance)
        assert list(a.linear_acceleration_covariance) == list(b.linear_acceleration_covariance)
        assert a.orientation == b.orientation and a.linear_acceleration == b.linear_acceleration


def test_a_temperature_topic_drives_the_device_as_the_engine_does(graph, probe):
    """sensor_msgs/Temperature, held by stamp, perturbs the plant like the engine's source."""
    from graph_cases import KEEP_ALL
    from mems_gyro_core import fast_engine
    from mems_gyro_core.design import build_design
    from mems_gyro_core.live_sensor import end_sample
    from mems_gyro_core.motion_input import HeldRateSource
    from mems_gyro_core.params import load_config
    from mems_gyro_core.temperature import ProfileTemperature, StampedTemperature
    from sensor_cases import motion_of
    from sensor_msgs.msg import Temperature
    over = {'sensor.source': 'twist', 'sensor.duration_s': 0.3, 'sensor.input_timeout_s': 1.0,
            'sensor.temperature_topic': 'die_temperature', 'temperature.profile': 'constant',
            'gyro.tc_drive_amplitude_per_k': 1e-3, 'gyro.tc_sense_frequency_per_k': 2e-5,
            **QUIET, **PRECONVERGED}
    temps = [(0, -20.0), (150 * MS, 60.0), (210 * MS, 150.0)]    # the last is refused
    pub = probe.publisher(Temperature, 'die_temperature', KEEP_ALL)
    drv = SensorDriver(probe, 'twist')
    node = graph.start_node('gyro_sensor', args=sensor_args(over))
    drv.wait_ready(node)
    assert probe.spin_until(lambda: pub.get_subscription_count() >= 1, 30.0)
    for stamp, value in temps:
        m = Temperature()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        m.temperature = value
        pub.publish(m)
    probe.spin_for(1.0)
    samples = profile(0, 32)
    drv.send(samples)
    r = drv.wait_exit(node)
    assert r.returncode == 0, node.output()
    assert 'rejected die_temperature temperature #1 (150.0 degC' in node.output()
    cfg = load_config(R1, overrides=over)
    d = build_design(cfg)
    held = StampedTemperature(d.timebase.period_ns,
                              ProfileTemperature(d.device.profile, d.timebase.period_s),
                              (-40.0, 85.0))
    for stamp, value in temps[:2]:
        assert held.push(stamp, value) is None
    n = end_sample(d.timebase, cfg.sensor.duration_s)
    src = HeldRateSource(motion_of(cfg, samples, 0), d.timebase.period_ns, 0)
    want = fast_engine.run(d, n / d.timebase.sample_rate_hz, rate_source=src,
                           temperature_source=held).streams['imu/data_raw'].values
    plain = fast_engine.run(d, n / d.timebase.sample_rate_hz,
                            rate_source=src).streams['imu/data_raw'].values
    _, w = drv.imu_pairs()
    assert np.array_equal(w[:, 2], want)
    assert not np.array_equal(want, plain)           # the temperature did act
    assert drv.counted('temperatures_accepted') == 2
    assert drv.counted('temperatures_rejected') == 1


@pytest.mark.parametrize('factor, pending', [(1e6, True), (1.0, False)])
def test_a_node_with_samples_left_takes_its_events_without_waiting(probe, factor, pending):
    """Flat out (or behind), the executor's wait between ticks is zero; paced, the period."""
    from mems_gyro_nodes.gyro_sensor_node import GyroSensorNode
    from rclpy.parameter import Parameter
    over = {'sensor.duration_s': 30.0, 'sensor.real_time_factor': factor,
            'wait_for_observers': 0, 'sensor.update_period_s': 0.01}
    node = GyroSensorNode(context=probe.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in over.items()])
    try:
        assert node.idle_timeout() == 0.01
        node.tick()      # fixes the epoch (the next output instant) and the pace
        time.sleep(0.02)
        node.tick()      # 30 s simulated take far more than one tick's budget, flat out
        assert node.loop.epoch is not None and not node.loop.done
        assert node.idle_timeout() == (0.0 if pending else 0.01)
    finally:
        node.destroy_node()
