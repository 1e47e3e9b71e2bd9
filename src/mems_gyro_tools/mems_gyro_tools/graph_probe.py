"""An rclpy node that collects the graph's output topics as stamped streams.

What a user's script or a test would write to watch the estimates: one
subscription per topic, reliable and deep, values kept as (stamp ns, value)
lists in arrival order, with the same field choice as the topic table
(z of the estimates and of rate_input).
"""

from __future__ import annotations

from typing import Dict, List, Sequence, Tuple

from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

OUTPUT_TOPICS = ('rate_estimate', 'quadrature_estimate', 'conventional/rate_estimate',
                 'conventional/quadrature_estimate')
PROBE_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)


class OutputProbe:
    def __init__(self, node: Node, topics: Sequence[str] = OUTPUT_TOPICS + ('rate_input',)):
        self.node = node
        self.data: Dict[str, List[Tuple[int, float]]] = {t: [] for t in topics}
        for t in topics:
            node.create_subscription(Vector3Stamped, t, self._cb(t), PROBE_QOS)

    def _cb(self, topic: str):
        store = self.data[topic]

        def cb(msg: Vector3Stamped) -> None:
            st = msg.header.stamp
            store.append((st.sec * 1_000_000_000 + st.nanosec, msg.vector.z))
        return cb

    def latest_ns(self, topic: str = 'rate_estimate') -> int:
        d = self.data.get(topic)
        return d[-1][0] if d else 0
