"""Fixtures of the launch-free integration tests (see graph_harness.py).

``ros_domain``  a leased ROS_DOMAIN_ID for this test; sets ROS_DOMAIN_ID,
                ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, RMW_IMPLEMENTATION in
                os.environ for the test; ``.domain_id``, ``.env`` (dict for
                node processes). Teardown: releases the ID and removes the
                Fast DDS shared-memory files left behind in /dev/shm.
``graph``       a ProcessGroup in that domain: ``graph.start_node('plant',
                args=[...])``, ``graph.start_process(argv)``; every process is
                stopped at teardown (SIGINT, SIGKILL after a grace period) and
                its output tail printed (shown when the test fails).
``start_node``  shortcut for ``graph.start_node``.
``probe``       an RclpyProbe (own Context, node, executor) in the domain.
``make_domain`` factory: ``make_domain()`` leases one more domain (released
                at teardown) and returns a RosDomain.
``make_probe``  factory: ``make_probe(domain_id, name=...)``.
"""

from __future__ import annotations

import dataclasses
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import graph_harness  # noqa: E402

_ENV_KEYS = ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'RMW_IMPLEMENTATION')


@dataclasses.dataclass
class RosDomain:
    domain_id: int
    env: dict
    lease: graph_harness.DomainLease = dataclasses.field(repr=False)


@pytest.fixture
def _shm_guard():
    """Snapshot /dev/shm first, clean up last (after processes and probes)."""
    before = graph_harness.shm_snapshot()
    yield
    graph_harness.cleanup_shm(before)


@pytest.fixture
def make_domain(_shm_guard):
    leases = []

    def _make(**extra_env) -> RosDomain:
        lease = graph_harness.lease_domain_id(exclude=[l.domain_id for l in leases])
        leases.append(lease)
        return RosDomain(lease.domain_id, graph_harness.ros_env(lease.domain_id, **extra_env),
                         lease)

    yield _make
    for lease in leases:
        lease.release()


@pytest.fixture
def ros_domain(make_domain, monkeypatch):
    domain = make_domain()
    # The in-process probe reads the discovery range and RMW from os.environ.
    for key in _ENV_KEYS:
        monkeypatch.setenv(key, domain.env[key])
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    monkeypatch.delenv('ROS_STATIC_PEERS', raising=False)
    return domain


@pytest.fixture
def graph(ros_domain, tmp_path):
    group = graph_harness.ProcessGroup(tmp_path / 'processes', ros_domain.env)
    yield group
    group.stop_all()
    if group.processes:
        print(group.report())


@pytest.fixture
def start_node(graph):
    return graph.start_node


@pytest.fixture
def make_probe(ros_domain):
    probes = []

    def _make(domain_id: int | None = None, name: str = 'test_probe',
              namespace: str = '') -> graph_harness.RclpyProbe:
        p = graph_harness.RclpyProbe(
            ros_domain.domain_id if domain_id is None else domain_id,
            name=name, namespace=namespace)
        probes.append(p)
        return p

    yield _make
    for p in reversed(probes):
        p.shutdown()


@pytest.fixture
def probe(make_probe):
    return make_probe()
