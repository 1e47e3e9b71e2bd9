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
Test helper node: publishes indexed geometry_msgs/PointStamped messages.

Message k (k = 0, 1, ...): header.stamp = stamp_ns(k) = round(k * 823.6 ns)
(computed from the index in integers, never by adding a rounded period),
header.frame_id = 'gyro', point = (k * 1e-9, k, -0.5 * k).

    point_publisher.py --topic T [-n N | --forever] [--rate HZ]
        [--string-topic S --string-every M] [--wait-subs]
        [--reliability reliable|best_effort] [--durability volatile|transient_local]
        [--depth D | --keep-all] [--subscribe-best-effort] [--params]
        [--report-every K] [--ros-args ...]

Prints 'matched' once every publisher has a subscription (with --wait-subs),
'published K' every --report-every messages, 'done N' after all N were
published and acknowledged. Exits 0 on SIGINT.
"""

import argparse
import contextlib
import sys
import time

from geometry_msgs.msg import PointStamped
import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String


def stamp_ns(k: int) -> int:
    return (k * 8236 + 5) // 10


def main() -> int:
    from rclpy.utilities import remove_ros_args

    p = argparse.ArgumentParser()
    p.add_argument('--topic', required=True)
    p.add_argument('-n', type=int, default=100)
    p.add_argument('--forever', action='store_true')
    p.add_argument('--rate', type=float, default=0.0, help='0: as fast as possible')
    p.add_argument('--string-topic')
    p.add_argument('--string-every', type=int, default=100)
    p.add_argument('--wait-subs', action='store_true')
    p.add_argument('--reliability', default='reliable')
    p.add_argument('--durability', default='volatile')
    p.add_argument('--depth', type=int, default=10)
    p.add_argument('--keep-all', action='store_true')
    p.add_argument('--subscribe-best-effort', action='store_true')
    p.add_argument('--params', action='store_true')
    p.add_argument('--report-every', type=int, default=0)
    p.add_argument('--node-name', default='point_publisher')
    args = p.parse_args(remove_ros_args(sys.argv)[1:])

    rclpy.init(args=sys.argv)
    node = rclpy.create_node(args.node_name)
    if args.params:
        node.declare_parameter('gain', 2.5)
        node.declare_parameter('label', 'mems')
        node.declare_parameter('samples_per_cycle', 64)
        node.declare_parameter('poles', [0.5, -0.25])
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_ALL if args.keep_all else HistoryPolicy.KEEP_LAST,
        depth=args.depth,
        reliability=(ReliabilityPolicy.RELIABLE if args.reliability == 'reliable'
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if args.durability == 'transient_local'
                    else DurabilityPolicy.VOLATILE))
    pub = node.create_publisher(PointStamped, args.topic, qos)
    pubs = [pub]
    spub = None
    if args.string_topic:
        spub = node.create_publisher(String, args.string_topic, qos)
        pubs.append(spub)
    received = []
    if args.subscribe_best_effort:
        node.create_subscription(
            PointStamped, args.topic, received.append,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    from rclpy.experimental import EventsExecutor
    executor = EventsExecutor()
    executor.add_node(node)

    try:
        if args.wait_subs:
            deadline = time.monotonic() + 60
            while any(p.get_subscription_count() < 1 for p in pubs):
                if time.monotonic() > deadline:
                    print('no subscription matched within 60 s', flush=True)
                    return 3
                executor.spin_once(timeout_sec=0.01)
            print('matched', flush=True)
        msg = PointStamped()
        msg.header.frame_id = 'gyro'
        period = 1.0 / args.rate if args.rate > 0 else 0.0
        next_t = time.monotonic()
        k = 0
        while args.forever or k < args.n:
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns(k), 10**9)
            msg.point.x = k * 1e-9
            msg.point.y = float(k)
            msg.point.z = -0.5 * k
            pub.publish(msg)
            if spub is not None and k % args.string_every == 0:
                spub.publish(String(data=f'k={k}'))
            k += 1
            if args.report_every and k % args.report_every == 0:
                print(f'published {k}', flush=True)
            if period:
                next_t += period
                while (left := next_t - time.monotonic()) > 0:
                    executor.spin_once(timeout_sec=left)
        for p_ in pubs:
            if not p_.wait_for_all_acked(Duration(seconds=30)):
                print(f'not all acked on {p_.topic_name}', flush=True)
                return 4
        print(f'done {k}', flush=True)
        if args.params:  # stay up for the parameter services
            while True:
                executor.spin_once(timeout_sec=0.1)
        return 0
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        return 0
    except Exception:  # noqa: BLE001 - publish() after a SIGINT shutdown
        if rclpy.ok():
            raise
        return 0
    finally:
        with contextlib.suppress(Exception):     # a teardown after a SIGINT shutdown
            node.destroy_node()
        with contextlib.suppress(Exception):     # whether or not the node went
            rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
