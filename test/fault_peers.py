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
"""Stand-ins for one node of the graph, in the test process, that inject a fault on a loop topic.

Each fake takes the real node's name (the start gate of its real peers
waits for that node), answers in lockstep like the node it replaces, and at
sample (or block) ``at`` sends a bad message instead of the right one:

``nan``        the value is NaN
``duplicate``  the previous sample (block) again
``stale``      a sample (block) from well before
``gap``        a later sample (block): the ones between never arrive
``stop``       nothing any more (a live but stuck node)

Messages are packed with the nodes' own codecs, so everything but the
fault is what the real node would send.  ``pubs`` lists every publisher a
fake has: the test starts it once each is matched.
"""

from __future__ import annotations

import math
import time

from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
from sensor_msgs.msg import JointState

from graph_cases import KEEP_ALL, R1
from mems_gyro_core import topics
from mems_gyro_core.params import load_config
from mems_gyro_core.timebase import Timebase
from mems_gyro_nodes.wire import (POINT_DOUBLES, VECTOR_DOUBLES, WRENCH_DOUBLES, JointStateBlockCodec,
                                  StampedCodec)

FAULTS = ('nan', 'duplicate', 'stale', 'gap')
R1_TIMEBASE = Timebase(64, 18970.186040016306)
BLOCK = 64          # R1's addon.block_samples
STALENESS = 1       # R1's addon.staleness_blocks
#: the tuner's graph (test_graph_options.TUNED without its run length): half-periods of 8 blocks
TUNER_OVERRIDES = {'tuner.enabled': True, 'perturbation.enabled': True,
                   'perturbation.stiffness_range': 0.045, 'gyro.mode_mismatch': 0.01,
                   'tuner.window_blocks': 8, 'tuner.settle_blocks': 2}
TUNER_WINDOW = 8 * BLOCK
DRIVE_OVERRIDES = {'drive.enabled': True, 'drive.nco_center_ratio': 1.001}


def faulty_index(fault: str, k: int, at: int) -> int:
    """The sample index the fake sends where ``k`` is due."""
    if k != at:
        return k
    return {'duplicate': k - 1, 'stale': max(k - 5, 0), 'gap': k + 3}.get(fault, k)


class _Fake:
    """A probe node that answers ``inbound`` messages on ``outbound``, with one fault."""

    def __init__(self, probe, fault: str, at: int):
        self.probe = probe
        self.fault = fault
        self.at = at
        self.sent = 0
        self.stopped = False
        self.fault_sent_at = None     # wall time (time.time()) of the faulty message
        self.tb = R1_TIMEBASE

    def ready(self) -> bool:
        """Whether every publisher of the fake has matched its consumer (then start it)."""
        return all(p.get_subscription_count() >= 1 for p in self.pubs)

    def _subscribe(self, msg_type, topic: str, callback) -> None:
        self.probe.node.create_subscription(msg_type, topic, callback, KEEP_ALL, raw=True)

    def _value(self, k: int, normal: float) -> float:
        return math.nan if self.fault == 'nan' and k == self.at else normal

    def _index(self, k: int) -> int:
        if k == self.at and self.fault_sent_at is None:
            self.fault_sent_at = time.time()
        if self.fault == 'stop' and k >= self.at:
            self.stopped = True
            return -1
        return faulty_index(self.fault, k, self.at)


class FakePlant(_Fake):
    """plant: sends position k, waits for the force of k, then sends k + 1."""

    topic = 'proof_mass/position'

    def __init__(self, probe, fault: str, at: int):
        super().__init__(probe, fault, at)
        self.pub = probe.node.create_publisher(PointStamped, self.topic, KEEP_ALL)
        self.pubs = [self.pub]
        self.codec = StampedCodec('gyro', POINT_DOUBLES)
        self.wrench = StampedCodec('gyro', WRENCH_DOUBLES)
        self._subscribe(WrenchStamped, 'sense/control_force', self._on_force)
        self.clock_pub = None

    def start(self) -> None:
        self._send(0)

    def _send(self, k: int) -> None:
        j = self._index(k)
        if j < 0:
            return
        self.pub.publish(self.codec.pack(self.tb.stamp_ns(j), 0.0, self._value(k, 1e-9), 0.0))
        self.sent += 1

    def _on_force(self, data: bytes) -> None:
        ts, _ = self.wrench.unpack(data)
        self._send(self.tb.index_from_ns(ts) + 1)


class FakeForceBalance(_Fake):
    """force_balance towards the plant: answers position k with a zero force for k."""

    topic = 'sense/control_force'

    def __init__(self, probe, fault: str, at: int):
        super().__init__(probe, fault, at)
        self.pub = probe.node.create_publisher(WrenchStamped, self.topic, KEEP_ALL)
        self.pubs = [self.pub]
        self.codec = StampedCodec('gyro', WRENCH_DOUBLES)
        self.point = StampedCodec('gyro', POINT_DOUBLES)
        self._subscribe(PointStamped, 'proof_mass/position', self._on_position)

    def start(self) -> None:
        """Nothing to send first: this stand-in only answers what it receives."""

    def _on_position(self, data: bytes) -> None:
        ts, _ = self.point.unpack(data)
        k = self.tb.index_from_ns(ts)
        j = self._index(k)
        if j < 0:
            return
        self.pub.publish(self.codec.pack(self.tb.stamp_ns(j), 0.0, self._value(k, 0.0), 0.0, 0.0, 0.0, 0.0))
        self.sent += 1


class FakeControlOutput(_Fake):
    """force_balance towards the add-on: u_C blocks, the next one when a compensation comes back."""

    topic = 'force_balance/control_output'

    def __init__(self, probe, fault: str, at: int):
        super().__init__(probe, fault, at)
        self.pub = probe.node.create_publisher(JointState, self.topic, KEEP_ALL)
        self.pubs = [self.pub]
        self.codec = JointStateBlockCodec('gyro')
        self.vector = StampedCodec('gyro', VECTOR_DOUBLES)
        self._subscribe(Vector3Stamped, 'compensation', self._on_compensation)

    def start(self) -> None:
        self._send(0)

    def _send(self, b: int) -> None:
        j = self._index(b)
        if j < 0:
            return
        values = [self._value(b, 1e-9 * math.sin(0.1 * i)) for i in range(BLOCK)]
        self.pub.publish(self.codec.pack(self.tb.stamp_ns(j * BLOCK), values))
        self.sent += 1

    def _on_compensation(self, data: bytes) -> None:
        ts, _ = self.vector.unpack(data)
        applies = self.tb.index_from_ns(ts)
        self._send(applies // BLOCK - STALENESS)   # block b's compensation applies from (b + 1 + S) M


class FakeAddon(_Fake):
    """adaptive_addon: answers each u_C block b with a zero compensation from (b + 1 + S) M."""

    topic = 'compensation'

    def __init__(self, probe, fault: str, at: int):
        super().__init__(probe, fault, at)
        self.pub = probe.node.create_publisher(Vector3Stamped, self.topic, KEEP_ALL)
        self.pubs = [self.pub]
        self.codec = StampedCodec('gyro', VECTOR_DOUBLES)
        self.block = JointStateBlockCodec('gyro')
        self._subscribe(JointState, 'force_balance/control_output', self._on_block)

    def start(self) -> None:
        """Nothing to send first: this stand-in only answers what it receives."""

    def _on_block(self, data: bytes) -> None:
        ts, _ = self.block.unpack(data)
        b = self.tb.index_from_ns(ts) // BLOCK
        j = self._index(b)
        if j < 0:
            return
        self.pub.publish(self.codec.pack(self.tb.stamp_ns((j + 1 + STALENESS) * BLOCK),
                                         self._value(b, 0.0), 0.0, 0.0))
        self.sent += 1


class _FakeDrive(_Fake):
    """drive: reference 0 first, then for each position k the drive force of k and reference k + 1.

    The fault is on ``topic`` (the force to the plant, or the reference to
    force_balance); the other topic carries the right messages.
    """

    def __init__(self, probe, fault: str, at: int):
        super().__init__(probe, fault, at)
        self.force_pub = probe.node.create_publisher(WrenchStamped, topics.DRIVE_FORCE, KEEP_ALL)
        self.ref_pub = probe.node.create_publisher(Vector3Stamped, topics.DRIVE_REFERENCE,
                                                   KEEP_ALL)
        self.pubs = [self.force_pub, self.ref_pub]
        self.pub = self.force_pub if self.topic == topics.DRIVE_FORCE else self.ref_pub
        self.wrench = StampedCodec('gyro', WRENCH_DOUBLES)
        self.vector = StampedCodec('gyro', VECTOR_DOUBLES)
        self.point = StampedCodec('gyro', POINT_DOUBLES)
        self._early = []        # positions that came before start(): answered after reference 0
        self._started = False
        self._subscribe(PointStamped, topics.POSITION, self._on_position)

    def _faulty(self, topic: str, k: int, normal: float):
        """(index, value) to send for sample k on ``topic``: the fault only on the fake's topic."""
        if topic != self.topic:
            return k, normal
        self.sent += 1
        return self._index(k), self._value(k, normal)

    def _send_reference(self, k: int) -> None:
        j, c = self._faulty(topics.DRIVE_REFERENCE, k, math.cos(0.1 * k))
        self.ref_pub.publish(self.vector.pack(self.tb.stamp_ns(j), c, math.sin(0.1 * k), 1e-6))

    def start(self) -> None:
        self._started = True
        self._send_reference(0)
        for data in self._early:
            self._on_position(data)

    def _on_position(self, data: bytes) -> None:
        if not self._started:
            self._early.append(data)
            return
        ts, _ = self.point.unpack(data)
        k = self.tb.index_from_ns(ts)
        j, f = self._faulty(topics.DRIVE_FORCE, k, 0.0)
        self.force_pub.publish(self.wrench.pack(self.tb.stamp_ns(j), f, 0.0, 0.0, 0.0, 0.0, 0.0))
        self._send_reference(k + 1)


class FakeDriveForce(_FakeDrive):
    """drive, with the fault on the drive force (consumed by the plant)."""

    topic = topics.DRIVE_FORCE


class FakeDriveReference(_FakeDrive):
    """drive, with the fault on the reference (consumed by force_balance)."""

    topic = topics.DRIVE_REFERENCE


class FakeTuner(FakeAddon):
    """tuner: command c (c = 1, 2, ...) once the u_C of sample c W - 1 arrived, due at c W + S M.

    ``at`` and the faulty indices count commands; the voltage is the
    configured initial one (the plant's mismatch then stays where it is).
    """

    topic = topics.SENSE_TUNING

    def __init__(self, probe, fault: str, at: int):
        self.voltage = load_config(R1, overrides=TUNER_OVERRIDES).tuner.initial_voltage_v
        self.commands = 0
        super().__init__(probe, fault, at)      # its publisher on topic, u_C blocks to _on_block

    @staticmethod
    def applies_from(c: int) -> int:
        """The sample command c applies from."""
        return c * TUNER_WINDOW + STALENESS * BLOCK

    def _on_block(self, data: bytes) -> None:
        ts, _, _, values = self.block.unpack_all(data)
        done = (self.tb.index_from_ns(ts) + len(values)) // TUNER_WINDOW
        while self.commands < done:
            self.commands += 1
            c = self.commands
            j = self._index(c)
            if j < 0:
                return
            self.pub.publish(self.codec.pack(self.tb.stamp_ns(self.applies_from(j)),
                                             self._value(c, self.voltage), 0.0, 0.0))
            self.sent += 1
