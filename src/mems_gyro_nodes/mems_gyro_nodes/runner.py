"""
Spin one or several loop nodes to the end of the run, and exit with a status.

Used by every node executable and by the composed runner: an
``EventsExecutor`` pumped with ``spin_once`` while a node still polls its
start gate (its ``process`` after every event) or an in-process link needs
draining after each event, else with ``spin_until_future_complete`` and a
timeout (the events back to back; ``spin()`` without a timeout busy-loops
in this rclpy); the watchdog between, and a clean shutdown.  Exit codes:
0 the run completed, 1 the graph failed, 2 the configuration was refused,
130 interrupted.
"""

from __future__ import annotations

import contextlib
import faulthandler
import os
import sys
import time
import traceback
from typing import Callable, List, Optional, Sequence

from mems_gyro_core.params import ConfigError
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.task import Future

from . import ros_params
from .dds_profile import use_node_profile
from .teardown_watch import TeardownWatch
from .type_support import load_type_supports

EXIT_OK, EXIT_FAILED, EXIT_CONFIG, EXIT_INTERRUPTED = 0, 1, 2, 130


def make_executor(context=None):
    try:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    except ImportError:  # pragma: no cover - older rclpy
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)


#: the longest the teardown after a run may take before the process dumps every thread's
#: stack to stderr and exits 1 (executor shutdown 1 s, node and rclpy teardown) [s]; the
#: native stacks come before it, where gdb is installed (teardown_watch)
TEARDOWN_LIMIT_S = 30.0
#: wall time between two checks of the peers and the watchdogs [s]
CHECK_PERIOD_S = 0.1
#: how long a node keeps taking what already arrived before it calls a vanished peer lost [s],
#: counted from the last sample it completed (a peer that finished may leave a backlog)
LOSS_DRAIN_S = 0.1
#: the longest that drain goes on while samples still complete [s]
LOSS_DRAIN_MAX_S = 5.0


def _pump(executor, link, timeout_s: float) -> None:
    executor.spin_once(timeout_sec=0.0 if link is not None and link.pending else timeout_s)
    if link is not None:
        link.drain()


def confirm_lost(nodes: Sequence, executor, link) -> None:
    """
    Fail the nodes whose peer vanished, after taking what that peer sent before it left.

    A peer that finished and left (the scenario once it sent its last rate,
    force_balance after its last force) may vanish from the graph before
    its last messages were taken from the queue: those are processed first,
    and a node that no longer needs the peer then is not failed.
    """
    now = time.monotonic()
    end, limit = now + LOSS_DRAIN_S, now + LOSS_DRAIN_MAX_S
    while now < end and now < limit:
        before = [n.sample_index() for n in nodes]
        _pump(executor, link, 0.01)
        for n in nodes:
            if not n.done and n.failure is None:
                n.process()
        now = time.monotonic()
        if [n.sample_index() for n in nodes] != before:
            end = now + LOSS_DRAIN_S
    for n in nodes:
        lost = n.lost_peers()
        if lost:
            n.peer_lost(lost)


def _spin_until_end(executor, nodes: Sequence, timeout_s: float) -> None:
    """
    Run the executor's events for up to ``timeout_s``, returning early once a node ends.

    Once every node has started, its callbacks drive it: nothing needs to
    run between two events, so the events run back to back inside the
    executor (``spin_until_future_complete``), not one ``spin_once`` call
    from Python per loop message. A node that finishes or fails sets the
    future (:meth:`LoopNode._signal_end`); a fresh one each call keeps the
    executor from piling a done-callback onto one future ten times a second.

    The nodes hold the future only while the executor spins on it: its
    done-callback stops the executor's event loop, and a loop stopped
    outside a spin stays stopped until the next spin call; had the run
    ended first, the executor's shutdown would find it stopped and skip
    removing the nodes' entities. A node that ends outside a spin (in
    ``confirm_lost``'s drain, say) sets nothing.
    """
    end = Future()
    for n in nodes:
        n.end_signal = end
    try:
        executor.spin_until_future_complete(end, timeout_sec=timeout_s)
    finally:
        for n in nodes:
            n.end_signal = None


def spin_nodes(nodes: Sequence, executor, spin_timeout_s: float = 0.05) -> int:
    """
    Pump until every node is done or one fails; returns an exit code.

    One event at a time while a node still polls its start gate, or with an
    in-process link (drained after each event); afterwards events run back
    to back until the next check or a node's end (:func:`_spin_until_end`).
    """
    for n in nodes:
        executor.add_node(n)
    next_check = time.monotonic() + CHECK_PERIOD_S
    starting = list(nodes)
    link = next((n.link for n in nodes if getattr(n, 'link', None) is not None), None)
    while True:
        try:
            if starting or link is not None:
                _pump(executor, link, spin_timeout_s)
            else:
                _spin_until_end(executor, nodes, max(0.0, next_check - time.monotonic()))
            now = time.monotonic()
            if now >= next_check:
                next_check = now + CHECK_PERIOD_S
                if any(n.lost_peers() for n in nodes):
                    confirm_lost(nodes, executor, link)
                for n in nodes:
                    n.check_watchdog()
        except (KeyboardInterrupt, ExternalShutdownException):
            raise
        except Exception as exc:  # a publish that timed out, a bug in a callback: stop, say why
            traceback.print_exc()
            name = nodes[0].get_name() if nodes else 'node'
            hint = (' (a reliable KEEP_ALL publisher blocks, then fails, when a subscriber cannot '
                    'keep up: is a slow recorder or probe subscribed?)'
                    if 'publish' in str(exc).lower() else '')
            if nodes:
                nodes[0].fail(f'{type(exc).__name__}: {exc}{hint}')
            else:
                print(f'[FATAL] {name}: {type(exc).__name__}: {exc}{hint}', file=sys.stderr)
            return EXIT_FAILED
        if starting:
            # until its peers are matched a node polls; afterwards its callbacks drive it
            for n in starting:
                if not n.done and n.failure is None:
                    n.process()
            starting = [n for n in starting if not n.started]
        status = _status(nodes)
        if status is not None:
            return status


def _status(nodes: Sequence) -> Optional[int]:
    """
    Return EXIT_FAILED once a node failed, EXIT_OK (after flushing) once all are done, else None.

    Asked after every spin call (with an in-process link, after every
    event): a plain loop, without the generator object that ``any`` and
    ``all`` of a generator expression would create each time.
    """
    for n in nodes:
        if n.failure:
            return EXIT_FAILED
    for n in nodes:
        if not n.done:
            return None
    for n in nodes:
        n.flush()
    return EXIT_OK


def pin_cpu(nodes: Sequence) -> None:
    """
    Pin the process to the ``cpu`` parameter of its (first) node.

    In strict lockstep the plant and force_balance never run at once, so a
    second core only adds wake-up latency between them (design.md section 2);
    ``MEMS_GYRO_CPUS=0`` (or ``0,1``) in the environment overrides it.
    """
    spec = os.environ.get('MEMS_GYRO_CPUS')
    cpus = None
    if spec:
        try:
            cpus = {int(c) for c in spec.split(',') if c.strip()}
        except ValueError:
            print(f'MEMS_GYRO_CPUS={spec!r} ignored: expected core numbers like 0 or 0,1',
                  file=sys.stderr)
    elif nodes and nodes[0].cfg.cpu >= 0:
        cpus = {nodes[0].cfg.cpu}
    if cpus:
        try:
            pin_process(cpus)
        except OSError as exc:
            nodes[0].get_logger().warning(f'cannot pin to cores {sorted(cpus)}: {exc}')


def pin_process(cpus) -> None:
    """
    Pin every thread of this process, not only the calling one.

    ``sched_setaffinity(0, ...)`` moves the calling thread alone; the DDS
    threads (shared-memory receivers, events) exist by the time the
    parameters are read, and each message passes through one of them on its
    way to the executor.  Left on the other core, every hand-off is a
    cross-core wake-up, which is what pinning was meant to remove.
    """
    try:
        tids = [int(t) for t in os.listdir('/proc/self/task')]
    except OSError:  # pragma: no cover - no procfs: the calling thread only
        tids = [0]
    for tid in tids:
        with contextlib.suppress(ProcessLookupError):  # a thread that just ended
            os.sched_setaffinity(tid, cpus)


def init_ros(args: Optional[List[str]] = None) -> None:
    """Start rclpy for a node process: every type support first, before any DDS thread runs."""
    load_type_supports()    # RELIABILITY.md row 83 (mems_gyro_nodes.type_support)
    rclpy.init(args=args)


def run(build: Callable[[], Sequence[object]], args: Optional[List[str]] = None,
        spin: Optional[Callable[[Sequence[object], object], int]] = None,
        node_profile: bool = True) -> int:
    """
    Create the nodes (``build`` returns them), spin them, shut down; returns the exit code.

    ``spin(nodes, executor)`` pumps until the run ends: :func:`spin_nodes`
    for the graph's nodes, gyro_sensor its own loop. ``node_profile``:
    point Fast DDS at the graph's profile (:func:`use_node_profile`); a
    sensor that other systems subscribe to keeps the user's DDS set-up.
    Every node process ends here the same way: bad parameters exit 2 with
    one line, a failure 1 naming the node, and a teardown that hangs says
    where (Python and native stacks) and ends instead of holding its run.
    """
    spin = spin_nodes if spin is None else spin
    # a fatal signal (a segfault in rcl or DDS) prints the Python stacks instead of nothing
    if not faulthandler.is_enabled():
        faulthandler.enable()
    if node_profile:
        try:
            use_node_profile()
        except ValueError as exc:    # MEMS_GYRO_DDS_TRANSPORT misspelt
            print(f'[FATAL] environment error: {exc}', file=sys.stderr)
            return EXIT_CONFIG
    ros_params.COMMAND_LINE = args
    try:
        init_ros(args)
    except RCLError as exc:      # rcl could not parse the --ros-args (a params file, a rule)
        print(f'[FATAL] parameter error: {exc}', file=sys.stderr)
        return EXIT_CONFIG
    nodes = []
    watch = TeardownWatch(TEARDOWN_LIMIT_S)
    try:
        try:
            nodes.extend(build())
        except ConfigError as exc:
            print(f'[FATAL] parameter error: {exc}', file=sys.stderr)
            return EXIT_CONFIG
        pin_cpu(nodes)
        executor = make_executor()
        try:
            code = spin(nodes, executor)
        finally:
            watch.arm()     # RELIABILITY.md row 81
            for n in nodes:     # no executor callback may outlive the entities it serves
                with contextlib.suppress(Exception):
                    executor.remove_node(n)
            executor.shutdown(timeout_sec=1.0)
        for n in nodes:
            if n.failure:
                print(f'[FATAL] {n.get_name()}: {n.failure}', file=sys.stderr)
        return code
    except (KeyboardInterrupt, ExternalShutdownException):
        return EXIT_INTERRUPTED
    finally:
        for n in nodes:
            with contextlib.suppress(Exception):  # pragma: no cover
                n.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        watch.cancel()
