"""Support code of the mems_gyro_tools tests (imported by conftest.py and tests).

A module with a unique name: several conftest.py exist in the workspace, so
``from conftest import ...`` would be ambiguous in a whole-workspace run.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PKG_ROOT = HERE.parent                      # src/mems_gyro_tools
REPO = PKG_ROOT.parent.parent               # the workspace
HELPERS = HERE / 'helper_nodes'

if str(REPO / 'test') not in sys.path:
    sys.path.insert(0, str(REPO / 'test'))
# The tests exercise this source tree, in-process and in the subprocesses
# alike (ToolsCtx.env puts PKG_ROOT first on PYTHONPATH), also when an
# installed copy of the package is on the path.
if str(PKG_ROOT) not in sys.path:
    sys.path.insert(0, str(PKG_ROOT))

import graph_harness  # noqa: E402

DOMAIN_RANGE = range(60, 101)
_ENV_KEYS = ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'RMW_IMPLEMENTATION')


def stamp_ns(k: int) -> int:
    """Header stamp of message k of helper_nodes/point_publisher.py."""
    return (k * 8236 + 5) // 10


@dataclasses.dataclass
class ToolsCtx:
    domain_id: int
    env: dict
    group: graph_harness.ProcessGroup
    tmp: Path

    def start(self, argv, name=None):
        return self.group.start_process([str(a) for a in argv], name=name)

    def start_publisher(self, *args, name='publisher'):
        return self.start([sys.executable, HELPERS / 'point_publisher.py', *args], name=name)

    def start_record(self, *args, name='record'):
        return self.start([sys.executable, '-m', 'mems_gyro_tools.record', *args], name=name)

    def inspect(self, *args, timeout: float = 60.0) -> subprocess.CompletedProcess:
        argv = [sys.executable, '-m', 'mems_gyro_tools.inspect_cli', *map(str, args)]
        try:
            return subprocess.run(argv, env=self.env, capture_output=True, text=True,
                                  timeout=timeout, stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired as exc:
            raise AssertionError(
                f'inspect {" ".join(map(str, args))} did not finish in {timeout} s\n'
                f'stdout: {exc.stdout}\nstderr: {exc.stderr}') from None

    def inspect_until(self, args, predicate, timeout: float = 60.0):
        """Re-run ``inspect args`` until ``predicate(result)``; the last result.

        DDS discovery on a loaded machine can take seconds: one call may see
        a partial graph, so a test waits for the condition, not for a time.
        """
        deadline = time.monotonic() + timeout
        while True:
            res = self.inspect(*args, timeout=max(10.0, deadline - time.monotonic() + 10))
            if predicate(res):
                return res
            if time.monotonic() >= deadline:
                raise AssertionError(
                    f'inspect {" ".join(map(str, args))}: condition not met within '
                    f'{timeout} s; last rc={res.returncode}\nstdout:\n{res.stdout}\n'
                    f'stderr:\n{res.stderr}\n' + self.group.report())
            time.sleep(0.2)


def lease_tools_domain():
    excluded = [i for i in range(graph_harness.DOMAIN_ID_MIN, graph_harness.DOMAIN_ID_MAX + 1)
                if i not in DOMAIN_RANGE]
    return graph_harness.lease_domain_id(exclude=excluded)


