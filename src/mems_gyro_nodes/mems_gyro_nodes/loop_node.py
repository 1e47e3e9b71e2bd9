"""
What every node of the lockstep graph shares: configuration, start gate, watchdog, exit.

A node here is a thin shell: callbacks only queue messages, and
:meth:`LoopNode.process` (called by the runner after each executor event)
hands them to the node's core step object.  Nothing in the loop depends on a
ROS timer; each node knows from its configuration how many samples the run
has, and stops by itself when it has done them.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque
import contextlib
import time
from typing import Dict, List, Optional, Sequence, Tuple, Union

from mems_gyro_core.design import build_design, LoopDesign
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter

from .liveness import LivenessLock, lock_path
from .messages import OUTPUT_QOS
from .missed_events import take_unannounced
from .peers import LoopPeers
from .ros_params import declare_gyro_parameters


#: how long a node goes without progress before it looks into its own loop readers [s]
UNANNOUNCED_CHECK_S = 0.5


class LoopFailure(RuntimeError):
    """The graph cannot go on: a peer stopped, a duplicate appeared, a message was lost."""


class LoopFault(Exception):
    """A loop message that must stop the graph (non-finite, undecodable); the text names it."""


_DESIGN_CACHE: Dict[int, LoopDesign] = {}


class LoopNode(Node, ABC):
    #: whether the node follows /clock (the plant owns time and does not)
    SIM_TIME = True
    #: remap of the sim-time clock: in a namespace, the node follows its own gyro's plant
    #: (``<ns>/clock``, which a namespaced plant always publishes), not the one gyro that
    #: publishes ``/clock``: with K gyros, ``/clock`` would otherwise fan out to every
    #: sim-time node of every gyro. Without a namespace ``clock`` is ``/clock`` itself.
    CLOCK_REMAP = ('--ros-args', '-r', '/clock:=clock')

    def __init__(self, name: str, link=None, **kwargs):
        """
        Declare the parameters and build the design.

        ``link``: an :class:`~mems_gyro_nodes.in_process.InProcessLink` shared with the other
        nodes of this process (the composed runner), used unless ``intra_process`` is false.
        """
        if self.SIM_TIME:
            kwargs['cli_args'] = list(kwargs.get('cli_args') or ()) + list(self.CLOCK_REMAP)
        super().__init__(name, **kwargs)
        # before any loop endpoint exists: a peer that matches one finds the lock held
        self._alive = LivenessLock(lock_path(self.context.get_domain_id(), self.get_namespace(),
                                             self.get_name()))
        self._alive.acquire()
        if self.SIM_TIME and 'use_sim_time' not in getattr(self, '_parameter_overrides', {}):
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        self.cfg = declare_gyro_parameters(self)
        key = hash(tuple(sorted((k, str(v)) for k, v in self.cfg.flat.items())))
        self.design = (_DESIGN_CACHE.get(key)
                       or _DESIGN_CACHE.setdefault(key, build_design(self.cfg)))
        self.timebase = self.design.timebase
        self.n_samples = self.timebase.samples_in(self.cfg.duration_s)
        self.done = False
        self.failure: Optional[str] = None
        self.rejected: Dict[str, int] = {}
        self._gate_open = False
        self._peers = LoopPeers(self, self.cfg.wait_for_observers)
        self._outputs: List[object] = []
        self._writes: Dict[object, object] = {}   # publisher -> its handle's publish_raw
        self._held: List[object] = []            # publisher handles held until destroy_node
        self._created = time.monotonic()
        self._last_progress = self._created
        self._started = None
        self._running = False      # a loop message from a peer was consumed after the start
        self.waiting_for = 'start'
        self._frame = self.cfg.frame_id
        self.link = link if (link is not None and self.cfg.intra_process) else None
        self._topic_names: Dict[object, str] = {}
        self._readers: List[Tuple[object, object]] = []   # DDS loop subscriptions, callbacks
        self.unannounced = 0      # loop messages taken with no executor event (missed_events)
        #: a future the runner's executor spins on, done when this node ends (runner.spin_nodes)
        self.end_signal = None

    # -- set-up helpers ------------------------------------------------------
    def loop_publisher(self, msg_type, topic: str, qos, peer: Union[None, str, Sequence[str]]):
        """Create a publisher that must reach ``peer`` (a name, or several) and the observers."""
        pub = self.create_publisher(msg_type, topic, qos)
        if peer and self.link is not None and self.link.carries(topic):
            peer = None   # handed over in the process: the peer need not subscribe through DDS
        self._peers.add_publisher(pub, pub.topic_name, peer)
        return self.register_output(pub)

    def register_output(self, pub):
        """
        Make ``pub`` one the node writes with :meth:`send` and flushes at its end.

        Its handle is held from here until :meth:`destroy_node`, so that a
        write is the handle's bare ``publish_raw`` (see :meth:`send`).
        """
        # resolved once: the property costs ~1.5 us per call
        self._topic_names[pub] = pub.topic_name
        self._outputs.append(pub)
        handle = pub.handle
        handle.__enter__()
        self._held.append(handle)
        self._writes[pub] = handle.publish_raw
        return pub

    def queued_subscription(self, msg_type, topic: str, qos, peer: Optional[str] = None) -> deque:
        """
        Subscribe raw (CDR bytes): the messages queue up and drive :meth:`process`.

        Processing from the callback keeps a loop sample to one executor
        event per message: the node reacts to what arrived, nothing polls.
        """
        q: deque = deque()
        wake = self.wake

        def on_message(data: bytes) -> None:
            q.append(data)
            wake()
        self.loop_subscription(msg_type, topic, on_message, qos, peer)
        return q

    def loop_subscription(self, msg_type, topic: str, callback, qos,
                          peer: Optional[str] = None) -> None:
        """
        Call ``callback(bytes)`` for every message: from the in-process link, else DDS.

        ``peer``: the node that publishes it; the start waits until its
        publisher is matched, and the node stops when it disappears.
        """
        if self.link is not None and self.link.carries(topic):
            self.link.subscribe(self.resolve_topic_name(topic), callback)
        else:
            sub = self.create_subscription(msg_type, topic, callback, qos, raw=True)
            self._readers.append((sub, callback))
            if peer:
                self._peers.add_subscription(sub, sub.topic_name, peer)

    def wake(self) -> None:
        """Run :meth:`process` now a message arrived, or (in-process link) when the link drains."""
        if self.done or self.failure is not None:
            return
        if self.link is not None:
            self.link.schedule(self)
        else:
            self.process()

    def output_publisher(self, msg_type, topic: str, qos=OUTPUT_QOS):
        return self.loop_publisher(msg_type, topic, qos, None)

    def send(self, pub, data: bytes) -> None:
        """
        Publish, treating a publish that timed out as back-pressure, not as an error.

        A reliable KEEP_ALL writer whose slowest reader (a recorder, a probe)
        lags blocks for the RMW's blocking time and then fails without
        writing the sample; the lockstep can wait, so try again until
        ``loop_timeout_s`` passes, then stop the graph saying why.

        The write is the publisher handle's ``publish_raw``, what
        ``Publisher.publish`` calls for bytes, without entering and leaving
        the handle's guard (two more calls into rclpy) each time: the node
        holds the handles of its publishers from
        :meth:`register_output` until :meth:`destroy_node`, so none is
        destroyed while in use.
        """
        try:
            self._writes[pub](data)
        except Exception as first:  # rclpy raises RCLError('... cannot publish data')
            self._stop_if_shut_down()
            self._publish_under_back_pressure(pub, data, first)
        if self.link is not None:
            self.link.deliver(self._topic_names[pub], data)

    def _publish_under_back_pressure(self, pub, data: bytes, first: Exception) -> None:
        deadline = time.monotonic() + self.cfg.loop_timeout_s
        self.get_logger().warning(f'{pub.topic_name}: a subscriber is not keeping up ({first}); '
                                  'waiting for it (back-pressure)', throttle_duration_sec=5.0)
        while True:
            try:
                pub.publish(data)
                return
            except Exception as exc:
                self._stop_if_shut_down()
                if time.monotonic() > deadline:
                    self.fail(f'{pub.topic_name}: could not publish for '
                              f'{self.cfg.loop_timeout_s} s: {exc} (a reliable subscriber stopped '
                              'reading: a stuck recorder or probe?)')
                    raise

    def _stop_if_shut_down(self) -> None:
        """
        Raise ExternalShutdownException once the context is shut down (SIGINT, SIGTERM).

        A publish then fails at once ('publisher's context is invalid'), which
        is no back-pressure to wait out: retrying it kept an interrupted
        force_balance spinning for ``loop_timeout_s``.
        """
        if not self.context.ok():
            raise ExternalShutdownException()

    def check_single_publisher(self, topic: str, role: str) -> bool:
        """Fail when a second node publishes a loop topic this node consumes."""
        n = self.count_publishers(self.resolve_topic_name(topic))
        if n > 1:
            self.fail(f'{n} publishers on {self.resolve_topic_name(topic)}: a second {role} runs '
                      'on this namespace; stopping rather than mixing their messages')
            return False
        return True

    def first_message_check(self, topic: str, k: int, expected: int) -> None:
        """Name what an out-of-order loop message means, then fail."""
        if expected == 0 and k > 0:
            what = (f'this node joined a run in progress at sample {k} '
                    '(another graph is running on this namespace and ROS_DOMAIN_ID)')
        elif k < expected:
            what = 'duplicate or stale (a second node publishes it on this namespace?)'
        else:
            what = f'gap: samples {expected}..{k - 1} never arrived'
        self.fail(f'{self.resolve_topic_name(topic)}: sample {k} while expecting {expected}: '
                  f'{what}')

    # -- run-time helpers ------------------------------------------------------
    @property
    def started(self) -> bool:
        """Whether the start gate opened: callbacks drive the node from here on."""
        return self._gate_open

    def gate_open(self) -> bool:
        """Open once every loop peer (and requested observer) is matched, in both directions."""
        if self._gate_open:
            return True
        if self._peers.missing():
            return False
        self._gate_open = True
        self._started = time.monotonic()
        self._peers.watch_local_peers(self.context.get_domain_id())
        self.get_logger().info(f'started: {self.n_samples} samples ({self.cfg.duration_s} s '
                               f'simulated) at {self.timebase.sample_rate_hz:.1f} Hz, peers '
                               f'matched after {self._started - self._created:.2f} s')
        return True

    def missing_peers(self) -> str:
        """Name the endpoints the start still waits for (for a message)."""
        return '; '.join(self._peers.missing())

    @abstractmethod
    def sample_index(self) -> int:
        """Return the next loop sample this node will complete (k - 1: the last it saw)."""

    def needs_peer(self, peer: str) -> bool:
        """Whether the node still needs messages from ``peer`` (a node that is done needs none)."""
        return not self.done and self.failure is None

    def lost_peers(self) -> List[Tuple[str, str]]:
        """(peer, topic) of the peers whose publisher vanished while this node still needs them."""
        if not self._gate_open or self.done or self.failure is not None:
            return []
        return self._peers.lost(self.needs_peer)

    def peer_lost(self, lost: List[Tuple[str, str]]) -> None:
        """Stop the graph, naming the lost peers and the last sample seen."""
        k = self.sample_index()
        names = ', '.join(sorted({p for p, _ in lost}))
        topics = ', '.join(t for _, t in lost)
        last = f'sample {k - 1}' if k > 0 else 'none (before sample 0)'
        if all(p in self._peers.ended for p, _ in lost):
            what = (f'its process on this host stopped or ended (the liveness lock it held is '
                    f'free); it fed {topics}')
        else:
            what = f'its publisher of {topics} is gone (the process died or was killed?)'
        self.fail(f'lost peer {names}: {what}; last sample seen: {last}; waiting for '
                  f'{self.waiting_for}')

    def progressed(self, heard: bool = True) -> None:
        """Reset the watchdog; ``heard``: a peer's loop message was consumed (the run is on)."""
        self._last_progress = time.monotonic()
        if heard and self._gate_open:
            self._running = True

    def reject(self, topic: str, why: str) -> None:
        """Count and log a rejected message; it is never integrated."""
        n = self.rejected.get(topic, 0) + 1
        self.rejected[topic] = n
        self.get_logger().error(f'rejected {topic} message #{n}: {why}', throttle_duration_sec=1.0)

    def loop_fault(self, topic: str, k: int, why: str) -> None:
        """
        Count a bad loop message, never use it, and stop the graph naming it.

        Holding and waiting would only turn it into a stall that names
        nothing; the peer that sent it is broken, so the run cannot be right.
        """
        n = self.rejected.get(topic, 0) + 1
        self.rejected[topic] = n
        self.fail(f'{self.resolve_topic_name(topic)}: sample {k}: {why}; a loop message cannot be '
                  'skipped, stopping the graph')

    def fail(self, why: str) -> None:
        """
        Stop this node, saying why, and free its liveness lock at once.

        The node takes no further part in the loop: its peers on this host
        learn it from the lock now, not when its process has finished its
        teardown (2.3 s once under load).
        """
        if self.failure is None:
            self.failure = why
            self.get_logger().fatal(why)
            alive = getattr(self, '_alive', None)
            if alive is not None:
                alive.release()
            self._signal_end()

    def finish(self) -> None:
        if not self.done:
            self.done = True
            wall = time.monotonic() - (self._started or time.monotonic())
            rate = self.n_samples / wall if wall > 0 else float('nan')
            extra = f'; rejected {self.rejected}' if self.rejected else ''
            self.get_logger().info(f'done: {self.n_samples} samples in {wall:.2f} s wall '
                                   f'({rate:,.0f} samples/s){extra}')
            self._signal_end()

    def _signal_end(self) -> None:
        """Let the runner's executor return: this node is done or failed."""
        end = getattr(self, 'end_signal', None)
        if end is not None and not end.done():
            end.set_result(True)

    def nodes_discovered(self) -> str:
        """
        Say which nodes of this namespace, and how many in the domain, discovery has shown.

        A start that never completes is a peer not running, or a peer whose
        process runs but whose participant, or only some of whose endpoints,
        discovery never delivered (RELIABILITY.md, rows 77 and 84): the list
        tells the two apart.
        """
        ns = self.get_namespace().rstrip('/')
        try:
            names = sorted(f'{n_ns.rstrip("/")}/{n}'
                           for n, n_ns in self.get_node_names_and_namespaces())
        except Exception as exc:  # noqa: BLE001 - a report of a failure must not fail
            return f'the nodes discovered could not be listed ({exc})'
        mine = [n for n in names if n.rpartition('/')[0] == ns]
        return (f'nodes discovered in {ns or "/"}: {", ".join(mine) or "none"} '
                f'({len(names)} in the domain)')

    def check_watchdog(self) -> None:
        """
        Stop a start longer than ``startup_timeout_s``, or a run stalled for ``loop_timeout_s``.

        Until a peer's first loop message has arrived, only the start-up
        wait runs: a peer still being discovered, or one waiting for its
        own peers, is not a stall.
        """
        if self.done or self.failure:
            return
        now = time.monotonic()
        if not self._running:
            waited = now - self._created
            if waited > self.cfg.startup_timeout_s:
                what = (f'still missing: {self.missing_peers()}' if not self._gate_open else
                        f'peers matched, but no loop message yet: waiting for {self.waiting_for}')
                self.fail(f'the graph did not start within startup_timeout_s = '
                          f'{self.cfg.startup_timeout_s} s; {what}; {self.nodes_discovered()} '
                          '(is the rest of the graph running, on this namespace and '
                          'ROS_DOMAIN_ID?)')
            return
        idle = now - self._last_progress
        if idle > UNANNOUNCED_CHECK_S and self._readers:
            n = take_unannounced(self._readers, lambda: self.done or self.failure is not None)
            if n:
                self.unannounced += n
                self.get_logger().warning(
                    f'took {n} loop message(s) that sat in a reader {idle:.2f} s with no executor '
                    f'event yet, waiting for {self.waiting_for} ({self.unannounced} in this run)')
                return
        if idle > self.cfg.loop_timeout_s:
            extra = f'; rejected so far: {self.rejected}' if self.rejected else ''
            self.fail(f'stalled for {idle:.1f} s waiting for {self.waiting_for} '
                      f'(a peer alive but stuck?){extra}')

    def flush(self, timeout_s: Optional[float] = None) -> None:
        """
        Wait until every reliable subscriber has acknowledged what was published.

        A recorder or probe may lag the loop by thousands of messages at the
        end of a run; the node waits for it up to ``loop_timeout_s`` (at
        least 5 s) and says so when a subscriber still has not acknowledged
        everything: its copy of the run would be incomplete.
        """
        from rclpy.duration import Duration
        seconds = max(5.0, self.cfg.loop_timeout_s) if timeout_s is None else timeout_s
        wait = Duration(seconds=seconds)
        for pub in self._outputs:
            acked = True
            with contextlib.suppress(Exception):  # pragma: no cover - a peer that left cannot ack
                acked = pub.wait_for_all_acked(wait)
            if not acked:
                self.get_logger().warning(f'{pub.topic_name}: a subscriber did not acknowledge '
                                          f'every message within {seconds} s of the end: its copy '
                                          'of the run is incomplete')

    def destroy_node(self) -> None:
        """Destroy the node, then free its liveness lock (a normal end leaves no lock file)."""
        self._writes.clear()
        for handle in self._held:      # the publishers may be destroyed now
            with contextlib.suppress(Exception):
                handle.__exit__(None, None, None)
        self._held.clear()
        try:
            super().destroy_node()
        finally:
            self._alive.release()

    @abstractmethod
    def process(self) -> None:
        """Hand the queued messages to the node's core step object."""
