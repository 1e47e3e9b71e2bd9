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

"""spin_nodes: one event at a time while a node polls its start, then back to back to its end."""

import json
import os
import signal
import subprocess
import sys

from mems_gyro_nodes import runner


class FakeNode:
    """A loop node as spin_nodes sees it: it starts after two polls and ends at sample 5."""

    def __init__(self, fail_at=None):
        self.done, self.failure, self.started, self.k = False, None, False, 0
        self.end_signal = None
        self.polls = self.flushed = 0
        self._fail_at = fail_at
        self.link = None

    def process(self):
        self.polls += 1
        self.started = self.polls >= 2

    def sample_index(self):
        return self.k

    def step(self):            # one loop message's callback
        self.k += 1
        if self.k == self._fail_at:
            self.failure = 'a loop message was lost'
        elif self.k >= 5:
            self.done = True
        else:
            return
        if self.end_signal is not None and not self.end_signal.done():   # LoopNode._signal_end
            self.end_signal.set_result(True)

    def lost_peers(self):
        return []

    def check_watchdog(self):
        self.watchdog_checks = getattr(self, 'watchdog_checks', 0) + 1

    def flush(self):
        self.flushed += 1


class FakeExecutor:
    """Record how spin_nodes pumps; each pump after the start delivers messages until the end."""

    def __init__(self, nodes):
        self.nodes, self.calls = nodes, []

    def add_node(self, node):
        self.calls.append('add_node')

    def spin_once(self, timeout_sec=None):
        self.calls.append('once')

    def spin_until_future_complete(self, future, timeout_sec=None):
        self.calls.append('until_end')
        assert all(n.end_signal is future for n in self.nodes)
        while not future.done():
            for n in self.nodes:
                n.step()


def test_events_run_back_to_back_once_every_node_started_and_the_end_returns_at_once():
    node = FakeNode()
    executor = FakeExecutor([node])
    assert runner.spin_nodes([node], executor) == runner.EXIT_OK
    assert executor.calls == ['add_node', 'once', 'once', 'until_end']
    assert node.k == 5 and node.flushed == 1


def test_a_failure_inside_the_back_to_back_events_ends_the_spin_with_exit_1():
    node = FakeNode(fail_at=3)
    executor = FakeExecutor([node])
    assert runner.spin_nodes([node], executor) == runner.EXIT_FAILED
    assert executor.calls[-1] == 'until_end' and node.k == 3 and node.flushed == 0


def test_the_nodes_hold_the_end_signal_only_while_the_executor_spins_on_it():
    node = FakeNode()
    executor = FakeExecutor([node])
    assert runner.spin_nodes([node], executor) == runner.EXIT_OK
    assert node.end_signal is None     # a node ending later (a drain) stops no executor loop


def test_with_an_in_process_link_every_event_is_pumped_on_its_own():
    class Link:
        pending = False
        drains = 0

        def drain(self):      # the in-process hand-over after each event
            self.drains += 1
            if node.started:
                node.step()
    node = FakeNode()
    node.link = Link()
    executor = FakeExecutor([node])
    assert runner.spin_nodes([node], executor) == runner.EXIT_OK
    pumps = executor.calls[1:]
    assert set(pumps) == {'once'} and node.link.drains == len(pumps)
    assert node.k == 5 and node.end_signal is None


def test_run_arms_a_teardown_limit_and_cancels_it_once_torn_down(monkeypatch):
    calls = []

    class Executor:

        def remove_node(self, node):
            calls.append('remove_node')

        def shutdown(self, timeout_sec=None):
            calls.append('shutdown')
    monkeypatch.setattr(runner, 'make_executor', Executor)
    monkeypatch.setattr(runner, 'spin_nodes', lambda nodes, executor: runner.EXIT_OK)
    monkeypatch.setattr(runner.faulthandler, 'dump_traceback_later',
                        lambda timeout, exit: calls.append(('armed', timeout, exit)))
    monkeypatch.setattr(runner.faulthandler, 'cancel_dump_traceback_later',
                        lambda: calls.append('cancelled'))
    monkeypatch.setenv('ROS_DOMAIN_ID', '97')
    assert runner.run(lambda: [], ['node']) == runner.EXIT_OK
    assert calls == [('armed', runner.TEARDOWN_LIMIT_S, True), 'shutdown', 'cancelled']


def test_a_node_run_by_hand_that_segfaults_names_its_python_stack():
    """``ros2 run`` sets no PYTHONFAULTHANDLER: run() turns the fault handler on itself."""
    code = ('import ctypes, sys\n'
            'from mems_gyro_nodes import runner\n'
            'def build_that_crashes():\n'
            '    ctypes.string_at(0)\n'
            'sys.exit(runner.run(build_that_crashes, ["node"]))\n')
    # the crash comes before any node, so no DDS participant: no domain of its own is needed
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONFAULTHANDLER'}
    res = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         timeout=120, cwd=os.getcwd())
    assert res.returncode == -signal.SIGSEGV, res.stderr
    assert 'Fatal Python error: Segmentation fault' in res.stderr
    assert 'build_that_crashes' in res.stderr and 'runner.py' in res.stderr


def test_every_imported_interface_has_its_type_support_before_the_first_node():
    """A fresh process: what run() loads before rclpy.init, and that nothing is left to load."""
    code = ('from mems_gyro_nodes import force_balance_node  # noqa: F401 (its messages)\n'
            'from mems_gyro_nodes.type_support import _interface_classes, load_type_supports\n'
            'from geometry_msgs.msg import WrenchStamped\n'
            'from rcl_interfaces.msg import ParameterEvent\n'
            'from rcl_interfaces.srv import GetParameters\n'
            'from service_msgs.msg import ServiceEventInfo\n'
            'before = [c._TYPE_SUPPORT is None for c in (WrenchStamped, ParameterEvent)]\n'
            'n = load_type_supports()\n'
            'left = [c.__name__ for c in _interface_classes() if c._TYPE_SUPPORT is None]\n'
            'after = [c._TYPE_SUPPORT is not None for c in (WrenchStamped, ParameterEvent, '
            'GetParameters, ServiceEventInfo)]\n'
            'import json\n'
            'print(json.dumps([before, n, left, after, load_type_supports()]))\n')
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, cwd=os.getcwd())
    assert res.returncode == 0, res.stderr
    before, n, left, after, again = json.loads(res.stdout.strip().splitlines()[-1])
    assert before == [True, True]       # nothing had loaded them: the test sees the loading
    assert n > 20 and left == [] and after == [True, True, True, True] and again == 0


def test_run_loads_the_type_supports_before_rclpy_init(monkeypatch):
    calls = []
    monkeypatch.setattr(runner, 'load_type_supports', lambda: calls.append('load'))

    def init(args=None):
        calls.append('init')
        raise runner.RCLError('stop here')
    monkeypatch.setattr(runner.rclpy, 'init', init)
    assert runner.run(lambda: [], ['node']) == runner.EXIT_CONFIG
    assert calls == ['load', 'init']


def test_gyro_sensor_starts_rclpy_through_the_same_init(monkeypatch):
    """A --ros-args that rcl cannot parse: one line and exit 2, as every graph node."""
    from mems_gyro_nodes import gyro_sensor_node

    def init(args=None):
        raise runner.RCLError('could not parse the params file')
    monkeypatch.setattr(runner.rclpy, 'init', init)
    assert gyro_sensor_node.main(['gyro_sensor']) == runner.EXIT_CONFIG


def test_gyro_sensor_runs_and_tears_down_as_the_graph_nodes_do(monkeypatch, capsys):
    """runner.run's one teardown, on the user's DDS set-up; a failure named on stderr (row 81)."""
    from mems_gyro_nodes import gyro_sensor_node
    calls = []

    class Watch:

        def __init__(self, limit_s):
            calls.append(('watch', limit_s))

        def arm(self):
            calls.append('arm')

        def cancel(self):
            calls.append('cancel')

    class Node:
        failure = 'imu/data_raw: a subscriber never acknowledged'

        def get_name(self):
            return 'gyro_sensor'

        def destroy_node(self):
            calls.append('destroy_node')

    class Executor:

        def remove_node(self, node):
            calls.append('remove_node')

        def shutdown(self, timeout_sec=None):
            calls.append('shutdown')

    def spin_sensor(node, executor):
        calls.append(('spin', type(node).__name__, type(executor).__name__))
        return runner.EXIT_FAILED

    monkeypatch.setattr(runner, 'TeardownWatch', Watch)
    monkeypatch.setattr(runner, 'init_ros', lambda args: calls.append('init'))
    monkeypatch.setattr(runner, 'use_node_profile', lambda: calls.append('node profile'))
    monkeypatch.setattr(runner, 'pin_cpu', lambda nodes: None)
    monkeypatch.setattr(runner, 'make_executor', Executor)
    monkeypatch.setattr(runner.rclpy, 'ok', lambda: False)
    monkeypatch.setattr(gyro_sensor_node, 'GyroSensorNode', Node)
    monkeypatch.setattr(gyro_sensor_node, 'spin_sensor', spin_sensor)
    assert gyro_sensor_node.main([]) == runner.EXIT_FAILED
    assert calls == ['init', ('watch', runner.TEARDOWN_LIMIT_S), ('spin', 'Node', 'Executor'),
                     'arm', 'remove_node', 'shutdown', 'destroy_node', 'cancel']
    assert capsys.readouterr().err == ('[FATAL] gyro_sensor: '
                                       'imu/data_raw: a subscriber never acknowledged\n')
