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
"""Start-up that discovery cannot break: late, staggered and missing peers, and observers first.

The cases that failed before: a node's start gate opened on an observer's
subscriptions before its peer's existed (sample 0 was then never delivered
to the peer), and a stall timer ran while a peer was still being
discovered.  Here the peers start seconds apart with a loop_timeout_s far
shorter than the gaps, and the run must still equal the reference engine.
"""

from __future__ import annotations

import time

from geometry_msgs.msg import PointStamped, Vector3Stamped

from graph_cases import (args_for, as_pairs, collect, engine_pairs, GLANCE, KEEP_ALL, NODES,
                         spin_until_quiet)

# loop_timeout_s shorter than the gaps between the peers' starts (5 s), long enough for a loaded
# machine mid-run (1 s stalled a run here under load, after every peer had started)
QUIET = {'noise.enabled': False, 'duration_s': 0.002, 'loop_timeout_s': 4.0}
GAP_S = 5.0


def test_observer_with_two_readers_does_not_open_the_plants_gate(graph, probe):
    """Two probe readers on position must not stand for force_balance's: sample 0 reaches it."""
    probe.subscribe(PointStamped, 'proof_mass/position', KEEP_ALL)
    got = collect(probe)             # also a best-effort glance at proof_mass/position: two readers
    over = {**QUIET, 'wait_for_observers': 1}
    first = [graph.start_node(n, args=args_for(over)) for n in ('scenario', 'plant')]
    probe.spin_for(GAP_S)            # longer than loop_timeout_s: no stall timer may run yet
    assert all(p.returncode is None for p in first), graph.report()
    assert 'no subscription of force_balance yet' not in first[1].output()   # it says so only at the end
    rest = [graph.start_node(n, args=args_for(over)) for n in ('force_balance', 'adaptive_addon')]
    procs = first + rest
    assert probe.spin_until(lambda: all(p.returncode is not None for p in procs), 90), graph.report()
    spin_until_quiet(probe, got, quiet_s=3.0)
    assert [p.returncode for p in procs] == [0, 0, 0, 0], graph.report()
    assert {t: as_pairs(v) for t, v in got.items()} == engine_pairs(over)


def test_peers_started_seconds_apart_in_any_order_run_to_the_end(graph, probe):
    got = collect(probe)
    over = {**QUIET, 'wait_for_observers': 1}
    procs = []
    for n in ('adaptive_addon', 'plant', 'force_balance', 'scenario'):
        procs.append(graph.start_node(n, args=args_for(over)))
        probe.spin_for(GAP_S)        # longer than loop_timeout_s between two peers
    assert probe.spin_until(lambda: all(p.returncode is not None for p in procs), 90), graph.report()
    spin_until_quiet(probe, got, quiet_s=3.0)
    assert [p.returncode for p in procs] == [0, 0, 0, 0], graph.report()
    assert {t: as_pairs(v) for t, v in got.items()} == engine_pairs(over)


def test_missing_peer_is_named_after_the_start_up_wait(graph):
    t0 = time.monotonic()
    p = graph.start_node('plant', args=args_for({**QUIET, 'wait_for_observers': 0, 'startup_timeout_s': 3.0}))
    r = p.wait(60)
    assert r.returncode == 1, r.output
    assert time.monotonic() - t0 >= 3.0
    out = r.output
    assert 'the graph did not start within startup_timeout_s = 3.0 s' in out, out
    assert 'nodes discovered in /: /plant (1 in the domain)' in out, out
    for missing in ('/proof_mass/position: no subscription of force_balance yet',
                    '/sense/control_force: no publisher of force_balance yet',
                    '/rate_input: no publisher of scenario yet'):
        assert missing in out, out


def test_observers_are_awaited_and_named(graph, probe):
    """wait_for_observers: 2 with one observer: the node waits, then names the topics short of one."""
    # long enough for every peer to be there: then only the second observer is missing. The
    # scenario gives up first: each node's wait runs from its own start, and a peer that gave
    # up before it would be gone from the graph by then (the CI failure of stop 16)
    over = {**QUIET, 'wait_for_observers': 2, 'startup_timeout_s': 45.0}
    for t in ('rate_input',):
        probe.subscribe(Vector3Stamped, t, GLANCE)
    procs = [graph.start_node(n, args=args_for({**over, 'startup_timeout_s': 20.0}
                                               if n == 'scenario' else over)) for n in NODES]
    assert probe.spin_until(lambda: all(p.returncode is not None for p in procs), 90), graph.report()
    scen = procs[0].output()
    assert procs[0].returncode == 1
    assert '/rate_input: 1 of 2 observer subscription(s)' in scen, scen


def test_a_peer_that_gave_up_first_is_named_as_gone(graph):
    """A peer seen by the start gate, then stopped by its own shorter wait: gone, not 'yet'."""
    over = {**QUIET, 'wait_for_observers': 0}
    early = graph.start_node('force_balance', args=args_for({**over, 'startup_timeout_s': 8.0}))
    plant = graph.start_node('plant', args=args_for({**over, 'startup_timeout_s': 20.0}))
    assert early.wait(60).returncode == 1
    r = plant.wait(60)
    assert r.returncode == 1, r.output
    assert ('/proof_mass/position: the subscription of force_balance is gone (listed before: '
            'that node stopped)') in r.output, r.output
    assert '/rate_input: no publisher of scenario yet' in r.output, r.output


TUNED = {'tuner.enabled': True, 'perturbation.enabled': True,
         'perturbation.stiffness_range': 0.045}
OPTION_GATES = {  # a node of an option alone, in a namespace of its own, and what it waits for
    'plant_drive': ('plant', {'drive.enabled': True}, (
        'proof_mass/position: no subscription of force_balance or drive yet',
        'drive/control_force: no publisher of drive yet')),
    'force_balance_drive': ('force_balance', {'drive.enabled': True}, (
        'drive/reference: no publisher of drive yet',)),
    'drive': ('drive', {'drive.enabled': True}, (
        'drive/control_force: no subscription of plant yet',
        'drive/reference: no subscription of force_balance yet',
        'proof_mass/position: no publisher of plant yet')),
    'plant_tuner': ('plant', TUNED, ('sense/tuning: no publisher of tuner yet',)),
    'force_balance_tuner': ('force_balance', TUNED, (
        'force_balance/control_output: no subscription of adaptive_addon or tuner yet',)),
    'tuner': ('tuner', TUNED, (
        'sense/tuning: no subscription of plant yet',
        'force_balance/control_output: no publisher of force_balance yet')),
}


def test_the_options_nodes_name_their_peers_in_the_start_gate(graph):
    """The drive and tuner nodes and their peers wait for each other by name, and say so."""
    over = {**QUIET, 'wait_for_observers': 0, 'startup_timeout_s': 3.0}
    procs = {case: graph.start_node(node, args=args_for({**over, **extra}, namespace='/' + case),
                                    name=case)
             for case, (node, extra, _) in OPTION_GATES.items()}
    for case, p in procs.items():
        r = p.wait(60)
        assert r.returncode == 1, (case, r.output)
        assert 'the graph did not start within startup_timeout_s = 3.0 s' in r.output, r.output
        for missing in OPTION_GATES[case][2]:
            assert f'/{case}/{missing}' in r.output, (case, missing, r.output)
        # four processes, one per namespace, in one domain: each lists itself alone in its own
        node = OPTION_GATES[case][0]
        assert f'nodes discovered in /{case}: /{case}/{node} (' in r.output, (case, r.output)
