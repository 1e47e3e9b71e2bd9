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
The ping-pong: its CDR codec, and a start-up that waits for discovery instead of racing it.

A pong that loses the first pings 0 (as a writer matched on one side only
does at start-up) and answers later ones twice: ping must re-send ping 0
until its first answer and ignore the duplicates; a lost answer after the
first is still an error.
"""

from geometry_msgs.msg import PointStamped, WrenchStamped
from mems_gyro_bench import pingpong
import pytest
import rclpy
from rclpy.serialization import deserialize_message, serialize_message


def test_codec_matches_rclpy_serialisation():
    m = deserialize_message(pingpong.Codec(3).pack(12345, 1.5, -2.0, 1.0), PointStamped)
    assert (m.header.frame_id, m.header.stamp.nanosec, m.point.x, m.point.y, m.point.z) == \
        ('gyro', 12345, 1.5, -2.0, 1.0)
    w = deserialize_message(pingpong.Codec(6).pack(7, 0.0, 3.0, 0.0, 0.0, 0.0, 0.0),
                            WrenchStamped)
    assert (w.header.stamp.nanosec, w.wrench.force.y) == (7, 3.0)
    assert pingpong.Codec(6).unpack(serialize_message(w)) == (7, (0.0, 3.0, 0.0, 0.0, 0.0, 0.0))


class LossyPong(pingpong.Pong):
    """Drops the first ``drop`` pings 0, answers every later ping 0 twice, loses ping ``lose``."""

    def __init__(self, node, drop: int, lose: int = -1):
        super().__init__(node, raw=False)
        self.drop, self.lose, self.zeros = drop, lose, 0

    def on_ping(self, m) -> None:
        k = m.header.stamp.nanosec
        if k == 0:
            self.zeros += 1
            if self.zeros <= self.drop:
                return
            super().on_ping(m)
        if k != self.lose:
            super().on_ping(m)


def _pair(probe, drop, lose=-1):
    pong = LossyPong(probe.node, drop, lose)
    ping_node = rclpy.create_node('ping', context=probe.context)
    probe.executor.add_node(ping_node)
    return pong, pingpong.Ping(ping_node, raw=False)


@pytest.mark.parametrize('mode', ['once', 'batch'])
def test_ping_resends_ping_0_until_answered_and_ignores_duplicates(probe, mode):
    pong, ping = _pair(probe, drop=3)
    res = pingpong._measure(probe.executor, ping, warmup=20, duration=0.3, timeout=10.0,
                            spin=0.01, resend=0.05, mode=mode)
    assert pong.zeros >= 4, 'ping 0 was re-sent until one got through'
    assert res['round_trips'] > 0 and ping.k > 20
    assert pong.answered > ping.k, 'the duplicate answers to ping 0 arrived and were ignored'


@pytest.mark.parametrize('mode', ['once', 'batch'])
def test_a_lost_answer_after_the_first_is_an_error(probe, mode):
    _, ping = _pair(probe, drop=0, lose=5)
    with pytest.raises(TimeoutError, match='no answer to ping 5'):
        pingpong._measure(probe.executor, ping, warmup=20, duration=0.3, timeout=1.0,
                          spin=0.01, resend=0.05, mode=mode)


def test_batch_pumping_runs_every_event_of_its_timeout_in_one_call():
    calls = []

    class Executor:

        def spin_once(self, timeout_sec=None):
            calls.append(('once', timeout_sec))

        def spin_until_future_complete(self, future, timeout_sec=None):
            calls.append(('batch', timeout_sec, future.done()))
    pingpong.pump(Executor(), 'batch', 0.05)
    pingpong.pump(Executor(), 'once', 0.02)
    assert calls == [('batch', 0.05, False), ('once', 0.02)]
