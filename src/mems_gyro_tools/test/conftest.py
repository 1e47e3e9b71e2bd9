"""Fixtures of the mems_gyro_tools tests (real DDS, one domain per test).

Built on the workspace harness ``test/graph_harness.py`` (domain leases with
flock, process groups stopped at teardown, /dev/shm cleanup), with domain
IDs leased only in 60..100 so these tests stay clear of the others'.

``tools``  a ToolsCtx (tools_testlib.py): ``.domain_id``, ``.env`` (for
           subprocesses: the domain, localhost discovery, Fast DDS,
           PYTHONPATH with this package's source), ``.group``
           (ProcessGroup), ``.tmp``; ``tools.start(argv, name)``,
           ``tools.start_publisher(...)``, ``tools.start_record(...)``,
           ``tools.inspect(...)``, ``tools.inspect_until(args, predicate)``.
           Also sets the domain in os.environ for in-process rclpy.
"""

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from tools_testlib import (  # noqa: E402
    PKG_ROOT, ToolsCtx, graph_harness, lease_tools_domain, _ENV_KEYS)


@pytest.fixture
def tools(tmp_path, monkeypatch):
    before = graph_harness.shm_snapshot()
    lease = lease_tools_domain()
    pythonpath = os.pathsep.join(
        [str(PKG_ROOT)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p])
    env = graph_harness.ros_env(lease.domain_id, PYTHONPATH=pythonpath)
    for key in _ENV_KEYS:
        monkeypatch.setenv(key, env[key])
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    monkeypatch.delenv('ROS_STATIC_PEERS', raising=False)
    group = graph_harness.ProcessGroup(tmp_path / 'processes', env)
    ctx = ToolsCtx(lease.domain_id, env, group, tmp_path)
    try:
        yield ctx
    finally:
        group.stop_all()
        if group.processes:
            print(group.report())
        lease.release()
        graph_harness.cleanup_shm(before)
