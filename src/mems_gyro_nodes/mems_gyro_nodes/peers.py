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
Who a node's loop peers are, whether they are matched both ways, and whether one was lost.

A reliable volatile writer owes a sample only to the readers it had
matched when it wrote it: a sample 0 written while the peer's reader was
still unknown to the writer is never delivered to it (it is sent to the
readers matched then, and a reader matched later starts after it).  A
subscriber count is not enough to know the peer is among them: a probe or
recorder with two readers on the topic makes the count 2 before the peer's
reader exists.  So the start gate asks the ROS graph which node each
endpoint belongs to, and opens only when the peer's endpoint is listed and
every listed endpoint is matched, in both directions (publishers see their
subscribers, subscriptions see their publishers).

After the start a peer is lost when its process on this host ends (the
lock of :mod:`mems_gyro_nodes.liveness` it held is free: within a check
period, 0.1 s, of a ``kill -9``, whatever ``loop_timeout_s`` is), or when
its publisher disappears from a subscription this node still needs (a peer
on another host: after the participant lease of
:mod:`mems_gyro_nodes.dds_profile`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import time
from typing import Callable, Dict, List, Sequence, Set, Tuple, Union

from . import liveness


#: the node name the ROS graph gives an endpoint whose participant's node list
#: (``ros_discovery_info``) has not arrived: the endpoint is known, its node is not
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


@dataclass
class _Endpoint:
    """One loop publisher or subscription and the peer node at its other end."""

    entity: object
    topic: str                 # fully qualified
    peers: Tuple[str, ...]     # empty: an output, only observers are awaited
    is_publisher: bool


class LoopPeers:
    """The loop endpoints of one node, checked through the ROS graph of that node."""

    #: the longest a peer found by the graph query goes unasked while nothing changed [s]
    FULL_CHECK_S = 1.0

    def __init__(self, node, observers: int):
        self._node = node
        self._observers = observers
        self._endpoints: List[_Endpoint] = []
        self._seen: Dict[int, Tuple[int, float]] = {}   # endpoint -> (matched, when) found
        #: (topic, peer) pairs the start-up wait has listed once: gone again means it left
        self._listed: Set[Tuple[str, str]] = set()
        self._local: Dict[str, Path] = {}      # peer -> its liveness lock, held at the start
        #: peers found lost because their process on this host ended (their lock is free)
        self.ended: Set[str] = set()

    def add_publisher(self, pub, topic: str, peer: Union[None, str, Sequence[str]]) -> None:
        """Add a publisher that must reach ``peer`` (one name or several) and the observers."""
        peers = () if not peer else ((peer,) if isinstance(peer, str) else tuple(peer))
        if peers or self._observers:
            self._endpoints.append(_Endpoint(pub, topic, peers, True))

    def add_subscription(self, sub, topic: str, peer: str) -> None:
        """Add a subscription fed by ``peer``: matched before the start, watched after it."""
        self._endpoints.append(_Endpoint(sub, topic, (peer,), False))

    @property
    def publishers(self) -> List[object]:
        """Return the publishers whose subscribers the gate waits for."""
        return [e.entity for e in self._endpoints if e.is_publisher]

    def _infos(self, e: _Endpoint):
        node = self._node
        if e.is_publisher:
            return node.get_subscriptions_info_by_topic(e.topic), e.entity.get_subscription_count()
        return node.get_publishers_info_by_topic(e.topic), e.entity.get_publisher_count()

    def _is_peer(self, info, peer: str) -> bool:
        return info.node_name == peer and info.node_namespace == self._node.get_namespace()

    def missing(self) -> List[str]:
        """Say what the start still waits for, a phrase per endpoint; empty: all matched."""
        out = []
        for e in self._endpoints:
            infos, matched = self._infos(e)
            side = 'subscription' if e.is_publisher else 'publisher'
            absent = [p for p in e.peers if not any(self._is_peer(i, p) for i in infos)]
            self._listed.update((e.topic, p) for p in e.peers if p not in absent)
            left = [p for p in absent if (e.topic, p) in self._listed]
            if left:
                # a peer that gave up its own wait first (each node's startup_timeout_s runs
                # from its own start): not a peer still to come
                out.append(f'{e.topic}: the {side} of {" or ".join(left)} is gone (listed '
                           'before: that node stopped)')
                absent = [p for p in absent if p not in left]
                if not absent:
                    continue
            if absent:
                unnamed = sum(1 for i in infos if i.node_name == UNKNOWN_NODE)
                extra = (f' ({unnamed} {side}(s) of a node whose name discovery has not brought '
                         'yet)' if unnamed else '')
                out.append(f'{e.topic}: no {side} of {" or ".join(absent)} yet{extra}')
                continue
            others = sum(1 for i in infos if not any(self._is_peer(i, p) for p in e.peers))
            if e.is_publisher and others < self._observers:
                out.append(f'{e.topic}: {others} of {self._observers} observer subscription(s)')
            elif matched < len(infos):
                out.append(f'{e.topic}: {matched} of {len(infos)} {side}(s) matched '
                           '(discovery still running, or a QoS-incompatible endpoint)')
        return out

    def peer_names(self) -> List[str]:
        """Return the peer nodes of the loop endpoints, each once, in the order added."""
        return list(dict.fromkeys(p for e in self._endpoints for p in e.peers))

    def watch_local_peers(self, domain_id: int) -> List[str]:
        """Note the peers whose process lives on this host now (their lock held); their names."""
        ns = self._node.get_namespace()
        for peer in self.peer_names():
            path = liveness.lock_path(domain_id, ns, peer)
            if liveness.is_held(path):
                self._local[peer] = path
        return sorted(self._local)

    def _topic_of(self, peer: str) -> str:
        subs = [e.topic for e in self._endpoints if peer in e.peers and not e.is_publisher]
        return (subs or [e.topic for e in self._endpoints if peer in e.peers])[0]

    def lost(self, still_needed: Callable[[str], bool]) -> List[Tuple[str, str]]:
        """
        (peer, topic) of each peer gone while it is needed: its process ended, or its publisher.

        The lock of a peer on this host is checked each time (a few system
        calls); the DDS graph is the evidence for a peer on another host.

        The graph query (every publisher's node, from the DDS graph cache) costs
        with the size of the graph, K gyros' endpoints, and runs ten times a
        second in every node: it is asked only when the subscription's matched
        publisher count (a counter of the subscription) changed since the last
        query found the peer, or ``FULL_CHECK_S`` after it.
        """
        out = []
        for peer, path in self._local.items():
            if still_needed(peer) and liveness.is_held(path) is not True:
                self.ended.add(peer)
                out.append((peer, self._topic_of(peer)))
        now = time.monotonic()
        for e in self._endpoints:
            if e.is_publisher or not still_needed(e.peers[0]) or e.peers[0] in self.ended:
                continue
            matched = e.entity.get_publisher_count()
            seen = self._seen.get(id(e))
            if (seen is not None and matched == seen[0] and matched > 0
                    and now - seen[1] < self.FULL_CHECK_S):
                continue
            infos, matched = self._infos(e)
            if matched == 0 or not any(self._is_peer(i, e.peers[0]) for i in infos):
                out.append((e.peers[0], e.topic))
                self._seen.pop(id(e), None)
            else:
                self._seen[id(e)] = (matched, now)
        return out
