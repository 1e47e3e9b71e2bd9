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
"""A node whose executor stops announcing messages takes them itself: the watchdog's reader check.

force_balance runs in this process, spun by the nodes' own ``spin_nodes``,
through an executor that once goes blind for longer than the reader check
waits (``UNANNOUNCED_CHECK_S``): it pumps nothing, as if the RMW's
new-message events were lost.  The other nodes are processes.  The run must
go on through the check (counted, logged) and end equal to the engine.
"""

from __future__ import annotations

import threading
import time

import rclpy

from graph_cases import args_for, collect, engine_pairs, as_pairs, spin_until_quiet, wait_all
from mems_gyro_core import topics
from mems_gyro_nodes import ros_params, runner
from mems_gyro_nodes.force_balance_node import ForceBalanceNode
from mems_gyro_nodes.loop_node import UNANNOUNCED_CHECK_S

DURATION = {'duration_s': 0.004}
BLIND_AT = 1500          # the sample after which the executor goes blind
BLIND_S = 3 * UNANNOUNCED_CHECK_S


class BlindOnce:
    """An executor that, once force_balance has reached BLIND_AT, pumps nothing for BLIND_S."""

    def __init__(self, inner, node_index):
        self.inner = inner
        self._index = node_index
        self.blind_from = None
        self.blind_until = None

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def _blind(self, timeout_sec) -> bool:
        """Sleep out the call's timeout instead of pumping, while blind; whether it did."""
        now = time.monotonic()
        if self.blind_from is None and self._index() >= BLIND_AT:
            self.blind_from, self.blind_until = now, now + BLIND_S
        if self.blind_until is not None and now < self.blind_until:
            time.sleep(min(timeout_sec or 0.0, self.blind_until - now))
            return True
        return False

    def spin_once(self, timeout_sec=None):
        if not self._blind(timeout_sec):
            self.inner.spin_once(timeout_sec=timeout_sec)

    def spin_until_future_complete(self, future, timeout_sec=None):
        if not self._blind(timeout_sec):
            self.inner.spin_until_future_complete(future, timeout_sec=timeout_sec)


def test_a_node_without_executor_events_goes_on_through_its_reader_check(graph, make_probe,
                                                                          monkeypatch):
    overrides = dict(DURATION)
    args = args_for(overrides)
    probe = make_probe(name='probe')
    got = collect(probe, topics.ESTIMATES)
    procs = [graph.start_node(n, args=args) for n in ('scenario', 'plant', 'adaptive_addon')]
    context = rclpy.Context()
    rclpy.init(context=context)
    monkeypatch.setattr(ros_params, 'COMMAND_LINE', ['force_balance', *args])
    result = {}
    fb = ForceBalanceNode(context=context, cli_args=args)
    executor = BlindOnce(runner.make_executor(context), fb.sample_index)

    def spin():
        try:
            result['code'] = runner.spin_nodes([fb], executor)
        finally:
            executor.inner.remove_node(fb)

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    try:
        assert probe.spin_until(lambda: not thread.is_alive(), 120), 'force_balance did not end'
        spin_until_quiet(probe, got)
        for p, r in zip(procs, wait_all(procs, 20.0)):
            assert r.returncode == 0, f'{p.name} exited {r.returncode}\n{p.output()}'
    finally:
        thread.join(5.0)
        executor.inner.shutdown(timeout_sec=1.0)
        fb.destroy_node()
        context.try_shutdown()
    assert result.get('code') == runner.EXIT_OK, fb.failure
    assert executor.blind_from is not None, 'the executor never went blind'
    # every blind half-second the check took the sample the lockstep waited for, and no more
    assert 2 <= fb.unannounced <= BLIND_S / UNANNOUNCED_CHECK_S + 1, fb.unannounced
    want = engine_pairs(overrides, topics.ESTIMATES)
    for t in topics.ESTIMATES:
        assert as_pairs(got[t]) == want[t], f'{t}: differs from the engine'
