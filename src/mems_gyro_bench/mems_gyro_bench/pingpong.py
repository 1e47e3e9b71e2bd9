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
A bare rclpy ping-pong: the round-trip ceiling the lockstep graph is measured against.

``ping`` publishes a ``geometry_msgs/PointStamped`` (like the plant's
``proof_mass/position``), ``pong`` answers each with a
``geometry_msgs/WrenchStamped`` (like force_balance's
``sense/control_force``) stamped alike, and ping sends the next one only
when the answer to the last has arrived: strict lockstep, one round trip per
loop sample, nothing else.  QoS as the graph's loop topics: reliable,
KEEP_ALL, volatile; the nodes' Fast DDS set-up (``mems_gyro_nodes.dds_profile``).

Variants (so the bench can put the graph beside each):

``--executor events``  ``rclpy.experimental.EventsExecutor`` pumped with
                       ``spin_once(timeout_sec=...)`` (its ``spin()`` busy-loops)
``--executor single``  the default ``SingleThreadedExecutor``
``--spin once``        one ``spin_once`` call per event (the default)
``--spin batch``       events back to back inside the executor
                       (``spin_until_future_complete`` on a future that only
                       the timeout ends), as the graph's nodes spin once
                       started (``mems_gyro_nodes.runner``)
``--raw``              publish CDR bytes and subscribe ``raw=True`` (what the
                       graph's nodes do); otherwise message objects
``--cpu N``            ``os.sched_setaffinity`` to core N (-1: not pinned)
``--inprocess``        ping and pong as two nodes of one process on one executor

Usage::

    python -m mems_gyro_bench.pingpong --role pong [options] &
    python -m mems_gyro_bench.pingpong --role ping --duration 3 [options]
    python -m mems_gyro_bench.pingpong --inprocess --duration 3 [options]

Start-up waits for discovery instead of racing it: ping waits until its
publisher and subscription are matched, then re-sends ping 0 every
``--resend`` seconds until the first answer arrives (a reliable writer
matched on one side may not be matched on the other yet, and a volatile
one does not replay what it sent before), ignoring the duplicate answers
to ping 0 that the re-sends cause (pong answers every ping it gets). Both
idle timers start when the peer is matched; after the first answer, a lost
answer is an error.

ping (or the in-process run) prints one JSON line: round trips, wall seconds
of the measurement (after ``--warmup`` round trips), round trips per second.
Exit codes: 0 done, 1 timeout (no peer, no first answer, or a lost answer).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import struct
import sys
import time
from typing import Optional, Sequence

PING_TOPIC = 'pingpong/position'
PONG_TOPIC = 'pingpong/control_force'
FRAME = 'gyro'


class Codec:
    """CDR (XCDR1 little endian) of a Header + n float64 message, as rclpy serialises it."""

    def __init__(self, n_doubles: int, frame_id: str = FRAME):
        raw = frame_id.encode() + b'\x00'
        off = 12 + len(raw)
        pad = (-off) % 8
        self._s = struct.Struct(f'<4siII{len(raw)}s{pad}x{n_doubles}d')
        self._raw = raw
        self._head = struct.Struct('<iI')
        self._vals_off = 4 + off + pad
        self._vals = struct.Struct(f'<{n_doubles}d')

    def pack(self, k: int, *values: float) -> bytes:
        return self._s.pack(b'\x00\x01\x00\x00', 0, k, len(self._raw), self._raw, *values)

    def unpack(self, data: bytes):
        _, k = self._head.unpack_from(data, 4)
        return k, self._vals.unpack_from(data, self._vals_off)


def qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def make_executor(kind: str, context):
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


class Pong:
    """Answers every ping with a WrenchStamped of the same stamp; stops on point.z = 1."""

    def __init__(self, node, raw: bool):
        from geometry_msgs.msg import PointStamped, WrenchStamped
        self.node = node
        self.raw = raw
        self.done = False
        self.last = time.monotonic()
        self.answered = 0
        self._in = Codec(3)
        self._out = Codec(6)
        self._msg = WrenchStamped()
        self._msg.header.frame_id = FRAME
        self.pub = node.create_publisher(WrenchStamped, PONG_TOPIC, qos())
        self.sub = node.create_subscription(PointStamped, PING_TOPIC, self.on_ping, qos(),
                                            raw=raw)

    def matched(self) -> bool:
        """Whether a ping's publisher and subscription are both matched."""
        return self.pub.get_subscription_count() >= 1 and self.sub.get_publisher_count() >= 1

    def on_ping(self, m) -> None:
        self.last = time.monotonic()
        if self.raw:
            k, (x, y, z) = self._in.unpack(m)
            self.pub.publish(self._out.pack(k, 0.0, -2.0 * y, 0.0, 0.0, 0.0, 0.0))
        else:
            k, y, z = m.header.stamp.nanosec, m.point.y, m.point.z
            out = self._msg
            out.header.stamp.nanosec = k
            out.wrench.force.y = -2.0 * y
            self.pub.publish(out)
        self.answered += 1
        if z == 1.0:
            self.done = True


class Ping:
    """Sends ping k + 1 when the answer to ping k arrives; counts round trips."""

    def __init__(self, node, raw: bool):
        from geometry_msgs.msg import PointStamped, WrenchStamped
        self.node = node
        self.raw = raw
        self.k = 0
        self.stop_at: Optional[int] = None
        self.done = False
        self.last = time.monotonic()
        self._out = Codec(3)
        self._in = Codec(6)
        self._msg = PointStamped()
        self._msg.header.frame_id = FRAME
        self.pub = node.create_publisher(PointStamped, PING_TOPIC, qos())
        self.sub = node.create_subscription(WrenchStamped, PONG_TOPIC, self.on_pong, qos(),
                                            raw=raw)

    def matched(self) -> bool:
        return self.pub.get_subscription_count() >= 1 and self.sub.get_publisher_count() >= 1

    def send(self, k: int, stop: bool = False) -> None:
        z = 1.0 if stop else 0.0
        if self.raw:
            self.pub.publish(self._out.pack(k, 1e-9 * k, 2e-9, z))
        else:
            m = self._msg
            m.header.stamp.nanosec = k
            m.point.x = 1e-9 * k
            m.point.y = 2e-9
            m.point.z = z
            self.pub.publish(m)

    def on_pong(self, m) -> None:
        if self.raw:
            k, _ = self._in.unpack(m)
        else:
            k = m.header.stamp.nanosec
        if k != self.k:
            if k == 0:
                return          # a duplicate answer to a re-sent ping 0
            raise RuntimeError(f'pong answered {k}, expected {self.k}')
        self.last = time.monotonic()
        self.k = k + 1
        if self.stop_at is not None and self.k > self.stop_at:
            self.done = True
            return
        self.send(self.k, stop=self.stop_at is not None and self.k == self.stop_at)


def _pin(cpu: int) -> None:
    if cpu >= 0:
        os.sched_setaffinity(0, {cpu})


def pump(executor, mode: str, timeout_sec: float) -> None:
    """Run the events of ``timeout_sec``: the first one only (``once``), or all (``batch``)."""
    if mode == 'batch':
        from rclpy.task import Future
        executor.spin_until_future_complete(Future(), timeout_sec=timeout_sec)
    else:
        executor.spin_once(timeout_sec=timeout_sec)


def _start(executor, ping: Ping, timeout: float, spin: float, resend: float) -> None:
    """Wait for the peer to match, then send ping 0 until its first answer arrives."""
    end = time.monotonic() + timeout
    while not ping.matched():
        executor.spin_once(timeout_sec=spin)
        if time.monotonic() > end:
            raise TimeoutError(f'no peer matched within {timeout} s')
    ping.last = time.monotonic()      # the idle timer starts once the peer is matched
    next_send = ping.last
    while ping.k == 0:
        now = time.monotonic()
        if now - ping.last > timeout:
            raise TimeoutError(f'no answer to ping 0 within {timeout} s of matching')
        if now >= next_send:
            ping.send(0)
            next_send = now + resend
        executor.spin_once(timeout_sec=min(spin, max(0.0, next_send - now)))


def _measure(executor, ping: Ping, warmup: int, duration: float, timeout: float, spin: float,
             resend: float = 0.2, mode: str = 'once') -> dict:
    """
    Warm up, then count round trips for ``duration`` wall seconds; stop the pong.

    ``mode``: how the executor is pumped once ping 0 was answered (:func:`pump`).
    """
    _start(executor, ping, timeout, spin, resend)
    while ping.k < warmup:
        pump(executor, mode, spin)
        if time.monotonic() - ping.last > timeout:
            raise TimeoutError(f'no answer to ping {ping.k}')
    k0, t0, e0 = ping.k, time.perf_counter(), time.time()
    t_end = t0 + duration
    while time.perf_counter() < t_end:
        pump(executor, mode, min(spin, max(0.0, t_end - time.perf_counter())))
        if time.monotonic() - ping.last > timeout:
            raise TimeoutError(f'no answer to ping {ping.k}')
    k1, t1, e1 = ping.k, time.perf_counter(), time.time()
    ping.stop_at = ping.k + 1
    while not ping.done:
        executor.spin_once(timeout_sec=spin)
        if time.monotonic() - ping.last > timeout:
            break
    n = k1 - k0
    return {'round_trips': n, 'wall_s': t1 - t0,
            'round_trips_per_s': n / (t1 - t0) if t1 > t0 else float('nan'),
            'start_epoch_s': e0, 'end_epoch_s': e1}


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog='pingpong', description=__doc__.split('\n\n')[0])
    ap.add_argument('--role', choices=('ping', 'pong'))
    ap.add_argument('--inprocess', action='store_true',
                    help='ping and pong as two nodes of one process')
    ap.add_argument('--executor', choices=('events', 'single'), default='events')
    ap.add_argument('--raw', action='store_true',
                    help='CDR bytes (raw=True subscriptions) instead of message objects')
    ap.add_argument('--cpu', type=int, default=-1,
                    help='pin the process to this core (-1: no pinning)')
    ap.add_argument('--duration', type=float, default=3.0, help='measured wall seconds (ping)')
    ap.add_argument('--warmup', type=int, default=500, help='round trips before the measurement')
    ap.add_argument('--timeout', type=float, default=30.0,
                    help='wall seconds without a peer or an answer')
    ap.add_argument('--spin-timeout', type=float, default=0.05,
                    help='timeout_sec of each spin call [s]')
    ap.add_argument('--spin', choices=('once', 'batch'), default='once',
                    help='once: a spin_once call per event; batch: events back to back')
    ap.add_argument('--resend', type=float, default=0.2,
                    help='seconds between re-sends of ping 0 until its first answer')
    ap.add_argument('--label', default='')
    args, ros = ap.parse_known_args(argv)
    if not args.inprocess and not args.role:
        ap.error('give --role ping|pong or --inprocess')
    _pin(args.cpu)
    # the DDS set-up of the graph's nodes (lease, heartbeat, their LOCALHOST transports)
    from mems_gyro_nodes.dds_profile import use_node_profile
    use_node_profile()
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(args=['pingpong', *ros], context=ctx)
    nodes = []
    code = 0
    try:
        ex = make_executor(args.executor, ctx)
        if args.inprocess or args.role == 'pong':
            pong_node = rclpy.create_node('pingpong_pong', context=ctx)
            nodes.append(pong_node)
            pong = Pong(pong_node, args.raw)
            ex.add_node(pong_node)
        if args.inprocess or args.role == 'ping':
            ping_node = rclpy.create_node('pingpong_ping', context=ctx)
            nodes.append(ping_node)
            ping = Ping(ping_node, args.raw)
            ex.add_node(ping_node)
            res = _measure(ex, ping, args.warmup, args.duration, args.timeout,
                           args.spin_timeout, args.resend, args.spin)
            res.update({'executor': args.executor, 'raw': args.raw, 'cpu': args.cpu,
                        'inprocess': args.inprocess, 'spin': args.spin, 'label': args.label})
            print(json.dumps(res), flush=True)
        else:
            while not pong.done:
                pump(ex, args.spin if pong.answered else 'once', args.spin_timeout)
                if not pong.answered and not pong.matched():
                    pong.last = time.monotonic()    # idle only once the ping is matched
                if time.monotonic() - pong.last > args.timeout:
                    print(f'pong: no ping for {args.timeout} s; stopping', file=sys.stderr)
                    code = 1
                    break
            # let the last answer be acknowledged
            with contextlib.suppress(Exception):  # pragma: no cover
                from rclpy.duration import Duration
                pong.pub.wait_for_all_acked(Duration(seconds=2.0))
    except (TimeoutError, RuntimeError) as exc:
        print(f'pingpong: {exc}', file=sys.stderr)
        code = 1
    except KeyboardInterrupt:
        code = 130
    finally:
        for n in nodes:
            n.destroy_node()
        with contextlib.suppress(Exception):  # pragma: no cover
            rclpy.shutdown(context=ctx)
    return code


if __name__ == '__main__':
    sys.exit(main())
