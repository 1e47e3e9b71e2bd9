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
"""Faults driven into a running graph: a killed node, a stuck one, a bad loop message, an intruder.

Every survivor must stop by itself, exit 1 and name what happened (the
peer, the topic, the sample); none may wait for ``loop_timeout_s`` when the
fault can be seen sooner.  ``loop_timeout_s`` is 60 s here, so a test that
passes in seconds shows the fault was seen by its own check, not the
watchdog.
"""

from __future__ import annotations

import re
import signal
import time

from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
import pytest

from fault_peers import (BLOCK, DRIVE_OVERRIDES, FakeAddon, FakeControlOutput, FakeDriveForce,
                         FakeDriveReference, FakeForceBalance, FakePlant, FakeTuner, FAULTS,
                         faulty_index, R1_TIMEBASE, STALENESS, TUNER_OVERRIDES)
from graph_cases import GLANCE, KEEP_ALL, NODES, args_for
from mems_gyro_nodes.wire import StampedCodec, WRENCH_DOUBLES

SLOW_WATCHDOG = {'loop_timeout_s': 60.0, 'wait_for_observers': 0, 'noise.enabled': False}
LONG_RUN = {**SLOW_WATCHDOG, 'duration_s': 1.0}
LOST = re.compile(r'\[FATAL\] \[(\d+\.\d+)\] \[(\w+)\]: lost peer (\w+)(, \w+)*: '
                  r'(?:its process on this host stopped or ended .*? it fed|its publisher of) '
                  r'(\S+) .*last sample seen: sample (\d+)')


def _wait_running(probe, graph, n: int = 5, timeout: float = 90.0) -> None:
    est = probe.subscribe(Vector3Stamped, 'conventional/rate_estimate', GLANCE)
    assert probe.spin_until(lambda: len(est) >= n, timeout), graph.report()


@pytest.mark.parametrize('victim', NODES)
def test_killed_node_is_named_by_every_survivor_within_a_second_or_so(graph, probe, victim):
    procs = {n: graph.start_node(n, args=args_for(LONG_RUN)) for n in NODES}
    _wait_running(probe, graph)
    killed_at = time.time()
    procs[victim].send_signal(signal.SIGKILL)
    survivors = [p for n, p in procs.items() if n != victim]
    assert probe.spin_until(lambda: all(p.returncode is not None for p in survivors), 30), graph.report()
    detections = {}
    for name, p in procs.items():
        if name == victim:
            continue
        assert p.returncode == 1, graph.report()
        m = LOST.search(p.output())
        assert m, p.output()
        detections[name] = (float(m.group(1)) - killed_at, m.group(3))
    print(f'kill -9 {victim}: detected by', {n: f'{d:.2f} s (lost {who})' for n, (d, who) in detections.items()})
    # its direct peers name it; the others name the peer that stopped because of it
    direct = {'plant': ('force_balance', 'scenario'), 'force_balance': ('plant', 'adaptive_addon'),
              'adaptive_addon': ('force_balance',), 'scenario': ('plant',)}[victim]
    for name in direct:
        assert detections[name][1] == victim, detections
    # the bound for its peers, far below loop_timeout_s (60 s) and the 5 s lease: the
    # liveness lock saw it, not the watchdog nor DDS (measured: 0.13-0.39 s); a node further away
    # learns it from the peer that stopped because of it (that peer frees its lock as it fails)
    assert max(detections[n][0] for n in direct) < 1.5, detections
    assert max(d for d, _ in detections.values()) < 5.0, detections
    for name in direct:
        assert 'its process on this host stopped or ended' in procs[name].output(), \
            procs[name].output()


def test_stopped_process_is_lost_too(graph, probe):
    """SIGSTOP freezes the DDS threads, but not the lock: the 5 s lease sees it, and they say so."""
    procs = {n: graph.start_node(n, args=args_for(LONG_RUN)) for n in NODES}
    _wait_running(probe, graph)
    procs['adaptive_addon'].send_signal(signal.SIGSTOP)
    fb = procs['force_balance']
    assert probe.spin_until(lambda: fb.returncode is not None, 30), graph.report()
    assert fb.returncode == 1
    assert 'lost peer adaptive_addon' in fb.output()
    procs['adaptive_addon'].send_signal(signal.SIGKILL)


def _expected(fake, fault: str, at: int):
    """(topic, what the consumer must say) for a fault of ``fake`` at ``at``."""
    if fake is FakeAddon:     # indices are the samples a compensation applies from
        due, sent = (at + 1 + STALENESS) * BLOCK, (faulty_index(fault, at, at) + 1 + STALENESS) * BLOCK
        if fault == 'nan':
            return 'compensation', rf'/compensation: sample {due}: non-finite compensation'
        return 'compensation', rf'compensation for sample {sent} received, expected {due}'
    if fake is FakeTuner:     # indices are commands; a command names the sample it applies from
        due, sent = FakeTuner.applies_from(at), FakeTuner.applies_from(faulty_index(fault, at, at))
        if fault == 'nan':
            return fake.topic, rf'/sense/tuning: sample {due}: non-finite tuning voltage'
        return fake.topic, rf'sense/tuning for sample {sent} received, expected {due}'
    scale = BLOCK if fake is FakeControlOutput else 1
    topic = fake.topic
    k, j = at * scale, faulty_index(fault, at, at) * scale
    if fault == 'nan':
        return topic, rf'/{topic}: sample {k}: .*non-finite'
    what = {'duplicate': 'duplicate or stale', 'stale': 'duplicate or stale',
            'gap': rf'gap: samples {k}\.\.{j - 1} never arrived'}[fault]
    return topic, rf'/{topic}: sample {j} while expecting {k}: {what}'


CASES = {  # the fake: the node it replaces, the real nodes, their overrides, the consumer
    FakePlant: ('plant', ('force_balance',), {'addon.enabled': False}, 'force_balance'),
    FakeForceBalance: ('force_balance', ('scenario', 'plant'), {'addon.enabled': False}, 'plant'),
    FakeControlOutput: ('force_balance', ('adaptive_addon',), {}, 'adaptive_addon'),
    FakeAddon: ('adaptive_addon', ('scenario', 'plant', 'force_balance'), {}, 'force_balance'),
    FakeDriveForce: ('drive', ('scenario', 'plant', 'force_balance'),
                     {'addon.enabled': False, **DRIVE_OVERRIDES}, 'plant'),
    FakeDriveReference: ('drive', ('scenario', 'plant', 'force_balance'),
                         {'addon.enabled': False, **DRIVE_OVERRIDES}, 'force_balance'),
    FakeTuner: ('tuner', ('scenario', 'plant', 'force_balance', 'adaptive_addon'), TUNER_OVERRIDES,
                'plant'),
}


@pytest.mark.parametrize('fault', FAULTS)
@pytest.mark.parametrize('fake', list(CASES), ids=lambda f: f.topic.replace('/', '_'))
def test_bad_loop_message_stops_the_graph_naming_topic_and_sample(graph, make_probe, fake, fault):
    name, real, extra, consumer = CASES[fake]
    at = 12
    over = {**LONG_RUN, **extra}
    procs = [graph.start_node(n, args=args_for(over)) for n in real]
    probe = make_probe(name=name)       # the real nodes' start gate waits for this node name
    f = fake(probe, fault, at)
    assert probe.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in f.pubs), 60), \
        graph.report()
    # and every real node's gate is open (its readers matched our writers, the other direction):
    # a first message written before a reader matched the writer was lost once (drive/reference 0)
    assert probe.spin_until(lambda: all('peers matched' in p.output() for p in procs), 120), \
        graph.report()
    f.start()
    assert probe.spin_until(lambda: any(p.returncode is not None for p in procs), 60), graph.report()
    p = next(p for p in procs if p.name.endswith(consumer))
    assert probe.spin_until(lambda: p.returncode is not None, 30), graph.report()
    assert p.returncode == 1, graph.report()
    topic, said = _expected(fake, fault, at)
    assert re.search(said, p.output()), (said, p.output())
    assert f.sent >= at, f.sent          # the run was under way when the fault came
    fatal = re.search(r'\[FATAL\] \[(\d+\.\d+)\]', p.output())
    print(f'{topic} {fault}: {consumer} stopped {float(fatal.group(1)) - f.fault_sent_at:.3f} s '
          'after the fault was sent')


def test_live_but_stuck_peer_is_caught_by_the_watchdog(graph, make_probe):
    over = {**SLOW_WATCHDOG, 'duration_s': 1.0, 'addon.enabled': False, 'loop_timeout_s': 2.0}
    fb = graph.start_node('force_balance', args=args_for(over))
    probe = make_probe(name='plant')
    f = FakePlant(probe, 'stop', 20)
    assert probe.spin_until(lambda: f.pub.get_subscription_count() >= 1, 60), graph.report()
    f.start()
    assert probe.spin_until(lambda: fb.returncode is not None, 30), graph.report()
    assert fb.returncode == 1
    assert re.search(r'stalled for 2\.\d s waiting for proof_mass/position of sample 20', fb.output()), \
        fb.output()
    assert f.stopped and f.sent == 20


def test_second_force_balance_that_really_publishes_is_caught_by_the_running_graph(graph, make_probe):
    """An intruder that answers every position with a force of its own: the plant stops the graph."""
    procs = {n: graph.start_node(n, args=args_for(LONG_RUN)) for n in NODES}
    probe = make_probe(name='intruder')
    _wait_running(probe, graph)
    force = probe.node.create_publisher(WrenchStamped, 'sense/control_force', KEEP_ALL)
    wrench = StampedCodec('gyro', WRENCH_DOUBLES)
    point = StampedCodec('gyro', 3)
    sent = []

    def answer(data: bytes) -> None:
        ts, _ = point.unpack(data)
        force.publish(wrench.pack(ts, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        sent.append(R1_TIMEBASE.index_from_ns(ts))
    probe.node.create_subscription(PointStamped, 'proof_mass/position', answer, KEEP_ALL, raw=True)
    plant = procs['plant']
    assert probe.spin_until(lambda: plant.returncode is not None, 60), graph.report()
    assert plant.returncode == 1
    out = plant.output()
    m = re.search(r'2 publishers on /sense/control_force|/sense/control_force: sample \d+ while '
                  r'expecting \d+: duplicate or stale', out)
    assert m, out
    if 'duplicate' in m.group(0):    # caught by its forces (else by its publisher, maybe first)
        assert sent, 'the intruder published'
    assert probe.spin_until(lambda: all(p.returncode is not None for p in procs.values()), 30), graph.report()
    assert all(p.returncode == 1 for p in procs.values()), graph.report()
