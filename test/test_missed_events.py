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
"""A message in a loop reader that no executor event announced is still taken, once, in order."""

from __future__ import annotations

import time

from geometry_msgs.msg import Vector3Stamped
from mems_gyro_nodes.messages import LOOP_QOS
from mems_gyro_nodes.missed_events import take_unannounced
from mems_gyro_nodes.wire import StampedCodec, VECTOR_DOUBLES


def test_messages_no_executor_saw_are_taken_in_order(probe, make_probe):
    quiet = make_probe(name='stalled_node')   # its node is never spun: nothing announces anything
    quiet.executor.remove_node(quiet.node)
    got = []
    sub = quiet.node.create_subscription(Vector3Stamped, 'compensation', got.append, LOOP_QOS,
                                         raw=True)
    pub = probe.node.create_publisher(Vector3Stamped, 'compensation', LOOP_QOS)
    assert probe.spin_until(lambda: pub.get_subscription_count() == 1
                            and sub.get_publisher_count() == 1, 30)
    codec = StampedCodec('imu_link', VECTOR_DOUBLES)
    sent = [codec.pack(k * 1000, float(k), 0.0, 0.0) for k in range(5)]
    for data in sent:
        pub.publish(data)
    taken = 0
    deadline = time.monotonic() + 10
    while taken < len(sent) and time.monotonic() < deadline:
        probe.spin_once(0.05)                 # the writer side keeps repairing
        taken += take_unannounced([(sub, got.append)])
    assert taken == len(sent) and got == sent
    assert take_unannounced([(sub, got.append)]) == 0      # nothing twice
    pub.publish(sent[0])
    pub.publish(sent[1])
    assert probe.spin_until(lambda: take_unannounced(
        [(sub, got.append)], stop=lambda: len(got) > len(sent)) > 0, 10)
    assert got[len(sent):] == [sent[0]]       # ``stop`` ends the taking after the first
