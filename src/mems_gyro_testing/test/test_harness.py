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
The launch-free harness itself, without the project's nodes.

A tiny rclpy talker subprocess, heard by the in-process probe in its domain
and not in another one; its Fast DDS files removed after a SIGKILL.
"""

import os
import signal

from harness_testlib import start_talker
import mems_gyro_testing as harness
from mems_gyro_testing import shm
import pytest
from std_msgs.msg import String


def test_env_and_domain(ros_domain, make_domain):
    env = ros_domain.env
    assert ros_domain.domain_id in harness.TEST_DOMAINS
    assert env['ROS_DOMAIN_ID'] == str(ros_domain.domain_id)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['RMW_IMPLEMENTATION'] == 'rmw_fastrtps_cpp'
    assert os.environ['ROS_DOMAIN_ID'] == str(ros_domain.domain_id)
    other = make_domain()
    assert other.domain_id != ros_domain.domain_id
    # the workspace is sourced: our packages are on AMENT_PREFIX_PATH
    assert harness.find_executable('mems_gyro_testing', 'clean_shm').name == 'clean_shm'


def test_talker_heard_in_its_domain(graph, probe, tmp_path):
    talker = start_talker(graph, 'harness_chatter', 'hello')
    got = probe.subscribe(String, 'harness_chatter')
    assert probe.spin_until(lambda: len(got) >= 3, timeout=30), talker.output()
    assert all(m.data.startswith('hello ') for m in got)
    result = talker.stop(sig=signal.SIGINT)
    assert result.returncode == 0, result.output
    assert 'talker published' in result.stdout
    assert talker.stdout_path.parent == tmp_path / 'processes'


def test_shm_cleanup_after_sigkill(graph):
    before = shm.shm_snapshot()
    talker = start_talker(graph, 'harness_shm', 'shm')
    assert talker.wait_for_output('talker up', timeout=30), talker.output()
    # the talker's own Fast DDS files, created during this test
    owned = shm.shm_files_of(talker.pid) - before
    owned = {n for n in owned if n.startswith('fastdds_') or n.startswith('fastrtps_')}
    assert owned, 'a Fast DDS participant maps files in /dev/shm'
    talker.stop(sig=signal.SIGKILL)
    assert talker.returncode == -signal.SIGKILL
    assert owned & shm.shm_snapshot(), 'SIGKILL leaves them behind'
    removed = shm.cleanup_shm(before)
    # gone, unless another live process (a concurrent run) uses one too: it maps
    # it, holds its _el lock, or it is the _el lock of a segment still in use
    left = owned & shm.shm_snapshot()
    in_use = shm.shm_in_use()
    kept = {n for n in left
            if n in in_use or (shm.SHM_DIR / f'{n}_el').exists()
            or (n.endswith('_el') and (shm.SHM_DIR / n[:-3]).exists())}
    # (a concurrent run's own clean-up may have removed some of them first)
    assert left <= kept, removed


def test_other_domain_does_not_hear(graph, probe, make_domain, make_probe):
    other = make_domain()
    assert other.domain_id != probe.domain_id
    deaf = make_probe(other.domain_id, name='deaf_probe')
    heard_here = probe.subscribe(String, 'harness_isolated')
    heard_there = deaf.subscribe(String, 'harness_isolated')
    talker = start_talker(graph, 'harness_isolated', 'isolated')

    def pump_both():
        deaf.spin_once(0.01)
        return len(heard_here) >= 5

    assert probe.spin_until(pump_both, timeout=30), talker.output()
    deaf.spin_for(1.0)
    assert heard_there == []
    assert deaf.node.count_publishers('/harness_isolated') == 0
    assert talker.is_running()


def test_find_executable_errors(ros_domain):
    with pytest.raises(FileNotFoundError, match='no executable'):
        harness.find_executable('mems_gyro_nodes', 'no_such_node', ros_domain.env)
    with pytest.raises(FileNotFoundError, match='not found'):
        harness.find_executable('no_such_package', 'x', ros_domain.env)


def test_wait_returns_exit_code_and_output(graph):
    proc = graph.start_process(
        harness.python_command('import sys; print("out"); print("err", file=sys.stderr); '
                               'sys.exit(3)'), name='exit3')
    result = proc.wait(timeout=30)
    assert result.returncode == 3
    assert result.stdout == 'out\n' and result.stderr == 'err\n'


def test_a_process_that_dies_of_a_segfault_leaves_its_python_stack(graph):
    """Row 83 of RELIABILITY.md: a node's SIGSEGV left an empty stderr and no clue."""
    proc = graph.start_process(harness.python_command(
        'import ctypes\n'
        'def crash_in_here():\n'
        '    ctypes.string_at(0)\n'
        'crash_in_here()\n'), name='segv')
    result = proc.wait(timeout=30)
    assert result.returncode == -signal.SIGSEGV
    assert 'Fatal Python error: Segmentation fault' in result.stderr
    assert 'crash_in_here' in result.stderr


def test_param_arg_writes_doubles_rcl_reads_as_doubles():
    """YAML 1.1 (rcl) reads 2e-05 as a string: every double keeps a point in its mantissa."""
    from mems_gyro_testing.launcher import param_arg
    assert [param_arg('x', v) for v in (2e-05, -1e-06, 3.0, 1e16, 0.25, True, 7)] == [
        'x:=2.0e-05', 'x:=-1.0e-06', 'x:=3.0', 'x:=1.0e+16', 'x:=0.25', 'x:=true', 'x:=7']
