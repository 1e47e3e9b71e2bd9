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
gyro_sensor: the whole closed loop in one node, driven by the robot's motion; imu/data_raw out.

A thin shell around :class:`mems_gyro_core.sensor_loop.SensorLoop` (the
compiled loop, the motion input, the epoch) and the plain classes of
:mod:`mems_gyro_core.live_sensor` (pace, real-time factor, health): the node
turns messages into their calls and their arrays into messages.

Time.  With ``use_sim_time`` the node follows ``/clock`` and simulates up to
the latest time for which it knows the input (the last input stamp, never
past the clock), so a simulator or ``ros2 bag play --clock`` drives it
deterministically.  Without it, the wall clock sets the pace.  Either way an
input lagging the clock by more than ``sensor.input_timeout_s`` is held and
the loop goes on (diagnostics WARN); a node that cannot keep up says so with
its real-time factor and publishes every output late rather than drop one.
"""

from __future__ import annotations

import os
import time
from typing import Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from mems_gyro_core import topics
from mems_gyro_core.kernel_thread import KernelThread
from mems_gyro_core.live_sensor import assess, ERROR, HealthInput, RealTimeMeter, WallPacer
from mems_gyro_core.motion_input import REASONS
from mems_gyro_core.params import ConfigError
from mems_gyro_core.sensor_loop import SensorLoop
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos_overriding_options import QoSOverridingOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, Temperature

from .messages import qos_profile
from .ros_params import declare_gyro_parameters
from .runner import EXIT_FAILED, EXIT_OK, run
from .sensor_wire import decode_angular, ImuCodec
from .wire import unpack_clock

#: motion sources: message type and default topic (the topic table's gyro_sensor rows)
SOURCES = {'twist': (TwistStamped, 'twist'), 'imu': (Imu, 'imu_ideal/data'),
           'odometry': (Odometry, 'odom'), 'vector3': (Vector3Stamped, topics.RATE_INPUT)}
#: imu/data_raw: reliable with a deep queue (a recorder sees every sample); best-effort
#: subscribers (robot_localization's SensorDataQoS) match it too
IMU_QOS = qos_profile(topics.SENSOR_BY_NAME[topics.IMU_DATA_RAW].qos)
INPUT_QOS = qos_profile(topics.SENSOR_INPUT_QOS)
#: /clock: only the latest matters; best effort matches any publisher
CLOCK_SUB_QOS = qos_profile(topics.SENSOR_CLOCK_QOS)
DIAG_QOS = qos_profile(topics.DIAGNOSTICS_QOS)
#: wall time one tick may spend simulating before the executor runs again
TICK_BUDGET_S = 0.05
#: how long the loop must trail the clock before the node says it cannot keep up [s]
BEHIND_FOR_S = 0.5


class GyroSensorNode(Node):
    """The live sensor; ``name`` and ``**kwargs`` as for rclpy.node.Node."""

    def __init__(self, name: str = 'gyro_sensor', **kwargs):
        super().__init__(name, **kwargs)
        self.cfg = declare_gyro_parameters(self)
        sc = self.cfg.sensor
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        if sc.real_time_factor != 1.0 and (self.sim_time or sc.source != 'scenario'):
            raise ConfigError('sensor.real_time_factor: only the scenario source in wall-clock '
                              'mode has a pace of its own (sim time and topic inputs set it)')
        cores = sorted(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else []
        if sc.kernel_cpu >= 0 and cores and sc.kernel_cpu not in cores:
            raise ConfigError(f'sensor.kernel_cpu = {sc.kernel_cpu}: not a core this process may '
                              f'run on ({", ".join(map(str, cores))}; -1: no pinning)')
        self.loop = SensorLoop(self.cfg)
        self.kernel = KernelThread(self.loop, sc.kernel_cpu)
        self.codec = ImuCodec(self.cfg.imu.frame_id, self.loop.variances())
        self.variances = self.loop.variances()
        self.imu_pub = self.create_publisher(Imu, topics.IMU_DATA_RAW, IMU_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, DIAG_QOS)
        self.clock_ns: Optional[int] = None
        if self.sim_time:
            self.create_subscription(Clock, topics.CLOCK, self._on_clock, CLOCK_SUB_QOS, raw=True)
        self.input_topic = None
        if sc.source != 'scenario':
            msg_type, default = SOURCES[sc.source]
            self.input_topic = sc.topic or default
            own = self.resolve_topic_name('imu/data_raw')
            if self.resolve_topic_name(self.input_topic) == own:
                raise ConfigError(f'sensor.topic = {self.input_topic!r} is this sensor output '
                                  f'{own}: give the ideal IMU another topic')
            self.create_subscription(msg_type, self.input_topic, self._on_input, INPUT_QOS,
                                     raw=True,
                                     qos_overriding_options=QoSOverridingOptions
                                     .with_default_policies())
        self.temperatures_accepted = self.temperatures_rejected = 0
        if sc.temperature_topic:       # the device temperature (issue 10), held by stamp
            self.create_subscription(Temperature, sc.temperature_topic, self._on_temperature,
                                     INPUT_QOS)
        self.meter = RealTimeMeter()
        self.pacer: Optional[WallPacer] = None
        self.failure: Optional[str] = None
        self._started = False
        self._pending = False      # the last tick left samples it may simulate (its budget)
        self._behind_since: Optional[float] = None
        self._rejected_reported = 0
        self._last_report = time.monotonic()
        self._last_warn = 0.0
        self._fs = self.loop.timebase.sample_rate_hz
        self._max_samples = max(1, int(sc.max_chunk_s * self._fs))
        self._tolerance_ns = int(max(0.1, 3.0 * sc.update_period_s) * sc.real_time_factor * 1e9)
        mode = 'sim time (/clock)' if self.sim_time else 'wall clock'
        src = 'scenario profile' if self.input_topic is None else \
            f'{sc.source} on {self.resolve_topic_name(self.input_topic)}'
        self.get_logger().info(
            f'{len(self.loop.designs)} gyro(s) at {self._fs:.1f} Hz loop, imu/data_raw at '
            f'{self.cfg.imu.rate_hz} Hz in {self.cfg.imu.frame_id}, motion from {src}, {mode}; '
            f'angular_velocity_covariance diagonal {["%.4g" % v for v in self.variances]}')

    # -- callbacks: store only ---------------------------------------------------------
    def _on_clock(self, data: bytes) -> None:
        ns = unpack_clock(data)
        if self.clock_ns is None or ns > self.clock_ns:
            self.clock_ns = ns

    def _now_ns(self) -> Optional[int]:
        """Return the clock the sensor follows: latest /clock (sim time) or the system time."""
        if self.sim_time:
            return self.clock_ns
        return time.time_ns()

    def _on_input(self, data: bytes) -> None:
        try:
            stamp, frame, w = decode_angular(self.cfg.sensor.source, data)
        except (ValueError, IndexError) as exc:     # short or garbled bytes
            self.loop.motion.rejected['malformed'] += 1
            self._log_rejection('malformed', f'{exc}')
            return
        why = self.loop.offer(stamp, w, self._now_ns(), frame)
        if why is not None:
            self._log_rejection(why, f'sample stamped {stamp} ns, frame {frame!r}, '
                                     f'angular velocity {tuple(w)}')

    def _on_temperature(self, msg: Temperature) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        why = self.loop.offer_temperature(stamp, float(msg.temperature))
        if why is None:
            self.temperatures_accepted += 1
            return
        self.temperatures_rejected += 1
        n = self.temperatures_rejected
        if n <= 10 or n % 100 == 0:
            self.get_logger().error(f'rejected {self.cfg.sensor.temperature_topic} temperature '
                                    f'#{n} ({msg.temperature} degC, stamped {stamp} ns): {why}')

    def _log_rejection(self, why: str, what: str) -> None:
        """Log the first rejections of each reason, then every 100th (rclpy throttles by site)."""
        n = self.loop.motion.rejected[why]
        if n <= 10 or n % 100 == 0:
            self.get_logger().error(f'rejected {self.input_topic} input #{n} for {why}: {what}')

    # -- the work, between executor events ------------------------------------------
    def tick(self) -> None:
        """Advance the loop as far as the clock and the input allow, then report if due."""
        now = self._now_ns()
        if not self._observed():
            now = None
        if now is not None and self.failure is None and not self.loop.done:
            if self.loop.epoch is None and self.loop.scenario:
                self.loop.start(now)
                if not self.sim_time:
                    self.pacer = WallPacer(self.loop.epoch, self.cfg.sensor.real_time_factor,
                                           self._tolerance_ns)
            if self.loop.epoch is not None:
                self._advance(now)
        if time.monotonic() - self._last_report >= self.cfg.sensor.diagnostics_period_s:
            self.report()

    def _observed(self) -> bool:
        """Start once ``wait_for_observers`` subscribers (recorders, probes) see imu/data_raw."""
        if self._started:
            return True
        n = self.cfg.wait_for_observers
        self._started = n == 0 or self.imu_pub.get_subscription_count() >= n
        return self._started

    def _target(self, now: int) -> Optional[int]:
        if self.pacer is not None:
            return self.pacer.target_ns(now)
        return self.loop.known_until(now - self.loop.epoch)

    def _advance(self, now: int) -> None:
        target = self._target(now)
        if target is None:
            return
        t0 = time.perf_counter()
        self._pending = False

        def more() -> bool:     # asked before each further chunk starts
            self._pending = time.perf_counter() - t0 > TICK_BUDGET_S
            return not self._pending
        try:
            # chunk i is published while the kernel thread computes chunk i + 1
            for chunks in self.kernel.chunks(target, self._max_samples, more):
                for c in chunks:
                    self._publish_imu(self.codec.pack_many(c.stamps_ns, c.angular))
        except (FloatingPointError, ValueError, RuntimeError) as exc:
            self.fail(f'{type(exc).__name__}: {exc}')
            return
        busy = time.perf_counter() - t0
        self.meter.add_busy(int(busy * 1e9))
        self.meter.mark(time.monotonic_ns(), self.loop.simulated_ns)
        self._warn_if_behind(target)

    def _publish_imu(self, messages) -> None:
        """Publish a chunk's CDR messages in order: Publisher.publish's bytes path, one hold."""
        handle = self.imu_pub.handle
        with handle:
            for data in messages:
                handle.publish_raw(data)

    def lag_ns(self) -> int:
        """How far the loop trails where the clock (and input) would let it be."""
        now = self._now_ns()
        if now is None or self.loop.epoch is None:
            return 0
        target = self._target(now)
        return 0 if target is None else max(0, target - self.loop.simulated_ns)

    def behind(self) -> bool:
        """
        Tell whether the loop has trailed the clock by more than the tolerance for a while.

        A burst of input (a bag played fast, a simulator's step) puts it behind for an
        instant; only a lag that lasts BEHIND_FOR_S of wall time means it cannot keep up.
        """
        if self.lag_ns() <= self._tolerance_ns:
            self._behind_since = None
            return False
        if self._behind_since is None:
            self._behind_since = time.monotonic()
        return time.monotonic() - self._behind_since >= BEHIND_FOR_S

    def _warn_if_behind(self, target: int) -> None:
        if not self.behind() or time.monotonic() - self._last_warn < 5.0:
            return
        self._last_warn = time.monotonic()
        rtf = self.meter.real_time_factor
        self.get_logger().warning(
            f'cannot keep up: achieved real-time factor {rtf if rtf is None else round(rtf, 3)} '
            f'(asked {self.cfg.sensor.real_time_factor if self.pacer else "the clock"}), '
            f'{self.lag_ns() * 1e-9:.3f} s behind; every output is still published, late')

    def fail(self, why: str) -> None:
        if self.failure is None:
            self.failure = why
            self.get_logger().fatal(why)
            self.report()

    # -- /diagnostics ---------------------------------------------------------------------
    def health(self) -> HealthInput:
        m = self.loop.motion
        rejected = sum(m.rejected.values()) if m is not None else 0
        now = self._now_ns()
        waiting = None
        if not self._started:
            waiting = f'{self.cfg.wait_for_observers} subscriber(s) of imu/data_raw'
        elif self.loop.epoch is None:
            waiting = '/clock' if self.sim_time and now is None else \
                f'the first sample on {self.input_topic}'
        rel = None if now is None or self.loop.epoch is None else now - self.loop.epoch
        h = HealthInput(
            simulated_s=self.loop.simulated_ns * 1e-9, settle_s=self.loop.settle_s,
            started=self.loop.epoch is not None, stopped=self.failure, waiting_for=waiting,
            input_lagging=bool(m is not None and rel is not None and m.lagging(rel)),
            rejected_now=rejected - self._rejected_reported, behind=self.behind(),
            real_time_factor=self.meter.real_time_factor,
            target_factor=self.cfg.sensor.real_time_factor, lag_s=self.lag_ns() * 1e-9)
        self._rejected_reported = rejected
        return h

    def report(self) -> None:
        """Publish /diagnostics: the sensor's status, then one status per axis."""
        self._last_report = time.monotonic()
        level, message = assess(self.health())
        name = self.get_fully_qualified_name()
        m = self.loop.motion
        rtf, cap = self.meter.real_time_factor, self.meter.capacity
        busy = self.kernel.busy_fraction
        values = {
            'mode': 'sim_time' if self.sim_time else 'wall_clock',
            'source': self.cfg.sensor.source,
            'simulated_time_s': f'{self.loop.simulated_ns * 1e-9:.6f}',
            'real_time_factor': 'nan' if rtf is None else f'{rtf:.6g}',
            'capacity_real_time_factor': 'nan' if cap is None else f'{cap:.6g}',
            'target_real_time_factor': f'{self.cfg.sensor.real_time_factor:.6g}'
            if self.pacer is not None else 'clock',
            'lag_s': f'{self.lag_ns() * 1e-9:.6f}',
            'imu_messages': str(self.loop.imu_count),
            'kernel_thread_busy': 'nan' if busy is None else f'{busy:.4f}',
            'settle_time_s': f'{self.loop.settle_s:.6g}',
        }
        if m is not None:
            values['inputs_accepted'] = str(m.accepted)
            values['inputs_rejected'] = str(sum(m.rejected.values()))
            for r in REASONS:
                values[f'inputs_rejected_{r}'] = str(m.rejected[r])
            values['input_held_s'] = f'{m.held_ns * 1e-9:.6f}'
        if self.loop.temperature is not None:
            values['temperatures_accepted'] = str(self.temperatures_accepted)
            values['temperatures_rejected'] = str(self.temperatures_rejected)
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        hw = f'mems_gyro x{len(self.loop.designs)}'
        st = DiagnosticStatus(level=bytes([level]), name=f'{name}: gyro', message=message,
                              hardware_id=hw,
                              values=[KeyValue(key=k, value=v) for k, v in values.items()])
        arr.status.append(st)
        for i, axis in enumerate(self.loop.names):
            r, q = float(self.loop.last_rate[i]), float(self.loop.last_quadrature[i])
            var = self.variances[i if len(self.loop.names) == 3 else 2]
            kv = {'rate_rad_s': f'{r:.9g}', 'quadrature_rad_s': f'{q:.9g}',
                  'imu_sample_variance_rad2_s2': f'{var:.6g}'}
            arr.status.append(DiagnosticStatus(
                level=bytes([level]), name=f'{name}: axis {axis}', hardware_id=hw,
                message=f'rate {r:.6g} rad/s, quadrature {q:.6g} rad/s',
                values=[KeyValue(key=k, value=v) for k, v in kv.items()]))
        self.diag_pub.publish(arr)
        if level == ERROR:
            self.get_logger().error(message)

    def idle_timeout(self) -> float:
        """
        Return how long the executor may wait for an event before the next tick [s].

        Zero when the last tick stopped on its budget with samples left it may
        simulate (behind its pace, or flat out); else the update period.
        """
        return 0.0 if self._pending else self.cfg.sensor.update_period_s

    def finish(self) -> None:
        """End the run: a last report, and every imu/data_raw message acknowledged."""
        self.report()
        for pub in (self.imu_pub, self.diag_pub):
            pub.wait_for_all_acked(Duration(seconds=5.0))
        m = self.loop.motion
        extra = '' if m is None else f'; inputs accepted {m.accepted}, rejected {m.rejected}'
        busy = self.kernel.busy_fraction
        if busy is not None:
            extra += f'; kernel thread busy {busy:.4f} of its run'
        self.get_logger().info(f'done: {self.loop.simulated_ns * 1e-9:.6f} s simulated, '
                               f'{self.loop.imu_count} imu/data_raw messages{extra}')

    def destroy_node(self) -> None:
        """Destroy the node once its kernel thread has ended."""
        self.kernel.close()
        super().destroy_node()


def spin_sensor(node: GyroSensorNode, executor) -> int:
    """Pump the executor and the loop until the run ends; returns an exit code."""
    executor.add_node(node)
    while node.failure is None and not node.loop.done:
        executor.spin_once(timeout_sec=node.idle_timeout())
        node.tick()
    if node.failure is not None:
        node.diag_pub.wait_for_all_acked(Duration(seconds=2.0))   # the ERROR status goes out
        return EXIT_FAILED
    node.finish()
    return EXIT_OK


def main(args=None) -> int:
    """Run gyro_sensor as runner.run runs the graph's nodes, on the user's DDS set-up."""
    return run(lambda: [GyroSensorNode()], args,
               spin=lambda nodes, executor: spin_sensor(nodes[0], executor), node_profile=False)


if __name__ == '__main__':
    raise SystemExit(main())
