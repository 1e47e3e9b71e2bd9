"""Launch-free harness for integration tests of ROS 2 node graphs.

No launch files: each test starts node processes itself, with its own
ROS_DOMAIN_ID, and talks to them from an in-process rclpy probe.

Plain classes and functions live here; test/conftest.py wraps them into
pytest fixtures (``ros_domain``, ``graph``, ``start_node``, ``probe``,
``make_domain``, ``make_probe``). Typical use::

    from geometry_msgs.msg import Vector3Stamped

    def test_plant_publishes(graph, probe):
        plant = graph.start_node(
            'plant', args=['--ros-args', '--params-file', CONFIG])
        got = probe.subscribe(Vector3Stamped, 'rate_estimate')
        assert probe.spin_until(lambda: len(got) >= 3, timeout=20), plant.output()
        result = plant.stop()          # SIGINT, then SIGKILL after a grace period
        assert result.returncode == 0, result.output

What it takes care of:

* domain IDs: ``lease_domain_id`` hands out an ID in 1..101 (the range that is
  safe for Fast DDS's port mapping on Linux), held with an flock(2) on a file
  in ``$TMPDIR/mems_gyro_ros_domains/`` for as long as the test runs, so that
  concurrent pytest runs on one machine (sharing the harness) never share a
  domain; a crashed run releases its locks with its process. The search
  starts at an offset derived from the PID and a counter, so two runs rarely
  even probe the same IDs. ID 0 (everybody's default) is never used.
* environment: ``ros_env`` gives ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE=
  LOCALHOST, RMW_IMPLEMENTATION=rmw_fastrtps_cpp, PYTHONUNBUFFERED=1 on top of
  the current environment (which carries AMENT_PREFIX_PATH, PYTHONPATH,
  LD_LIBRARY_PATH of the sourced workspace and the ROS wheels).
* processes: ``ProcessGroup.start_node`` finds ``<prefix>/lib/<package>/<exe>``
  through AMENT_PREFIX_PATH, like ``ros2 run``; stdout and stderr go to files;
  every process gets its own process group and a parent-death SIGKILL
  (PR_SET_PDEATHSIG), so that nothing outlives a killed pytest; ``stop_all``
  sends SIGINT, then SIGKILL after a grace period, to every process group.
  The parent-death signal follows the *thread* that started the process:
  start nodes from the test's main thread (or pass die_with_parent=False).
  A node is expected to exit 0 on SIGINT; rclpy's default handler can make
  ``rclpy.spin`` raise RCLError ('context is not valid') instead of
  ExternalShutdownException when the signal lands between two waits, so catch
  both or use an own SIGINT flag (see test_harness.py's talker).
* Fast DDS shared memory: ``shm_snapshot`` before, ``cleanup_shm`` after:
  removes the /dev/shm/fastdds_* / fastrtps_* (and sem.*) files created
  meanwhile that no live process maps, holds open, or keeps flocked through
  its ``<name>_el`` lock file (a SIGKILLed participant leaves them behind).
  Fast DDS 3 names them fastdds_<guid>, fastdds_port<N> (N from the domain's
  port range, plus fastdds_port7000.. shared by every domain),
  sem.fastdds_port<N>_mutex, each with a ``_el`` lock file.
* ``RclpyProbe``: an own rclpy Context (``rclpy.init(context=..., domain_id=...)``),
  a node and a SingleThreadedExecutor, pumped with ``spin_once(timeout_sec=...)``
  in ``spin_until(predicate, timeout)``, as in rclpy's test_time_source.py.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Iterable, Mapping, Optional, Sequence

from mems_gyro_tools.ros_sandbox import (  # noqa: F401  (re-exported: SHM_DIR, shm_files_of)
    SHM_DIR, DomainLease, _shm_in_use, cleanup_shm, lease_domain, ros_env, shm_files_of, shm_snapshot)

__all__ = [
    'DOMAIN_ID_MIN', 'DOMAIN_ID_MAX', 'DomainLease', 'lease_domain_id',
    'ros_env', 'find_executable', 'ProcessResult', 'NodeProcess',
    'ProcessGroup', 'shm_snapshot', 'shm_files_of', 'cleanup_shm', 'RclpyProbe',
    'python_command',
]

# ---------------------------------------------------------------------------
# domain IDs
# ---------------------------------------------------------------------------

DOMAIN_ID_MIN = 1
DOMAIN_ID_MAX = 101          # inclusive; 0..101 is safe for Fast DDS on Linux

_lease_counter = itertools.count()


def lease_domain_id(exclude: Iterable[int] = ()) -> DomainLease:
    """Lease a domain ID no other cooperating process on this machine holds.

    The lock files are mems_gyro_tools.ros_sandbox's (the bench uses the same
    ones), so tests and benchmarks never share a domain; the search starts at
    an offset from the PID and a counter, so two runs rarely probe the same IDs.
    """
    excluded = set(exclude)
    ids = [i for i in range(DOMAIN_ID_MIN, DOMAIN_ID_MAX + 1) if i not in excluded]
    start = (os.getpid() * 7 + next(_lease_counter) * 13) % len(ids)
    return lease_domain(ids, start)


# ---------------------------------------------------------------------------
# processes
# ---------------------------------------------------------------------------

def find_executable(package: str, executable: str,
                    env: Optional[Mapping[str, str]] = None) -> Path:
    """``<prefix>/lib/<package>/<executable>`` of the first prefix on
    AMENT_PREFIX_PATH that has the package in its ament index (like ros2 run)."""
    env = os.environ if env is None else env
    prefixes = [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if not prefixes:
        raise RuntimeError(
            'AMENT_PREFIX_PATH is not set: run the tests in the sourced workspace '
            '(make test, or scripts/with_ws python -m pytest ...)')
    for prefix in prefixes:
        marker = Path(prefix, 'share', 'ament_index', 'resource_index', 'packages', package)
        if not marker.exists():
            continue
        exe = Path(prefix, 'lib', package, executable)
        if exe.is_file() and os.access(exe, os.X_OK):
            return exe
        libdir = Path(prefix, 'lib', package)
        have = sorted(p.name for p in libdir.iterdir()) if libdir.is_dir() else []
        raise FileNotFoundError(
            f"package '{package}' (in {prefix}) has no executable '{executable}'; "
            f'it has: {have}')
    raise FileNotFoundError(
        f"package '{package}' not found on AMENT_PREFIX_PATH {prefixes}")


@dataclasses.dataclass
class ProcessResult:
    returncode: int
    stdout: str
    stderr: str

    @property
    def output(self) -> str:
        return self.stdout + self.stderr


# Runs argv[2:] (exec, same PID) with PR_SET_PDEATHSIG=SIGKILL. A Python
# trampoline rather than `setpriv --pdeathsig` (which did not take effect here,
# util-linux 2.38) or preexec_fn (unsafe with the DDS threads of the probe).
_PDEATHSIG_EXEC = (
    'import ctypes, os, signal, sys\n'
    'ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)\n'
    'if os.getppid() != int(sys.argv[1]):\n'
    '    sys.exit("parent exited before the node started")\n'
    'os.execvp(sys.argv[2], sys.argv[2:])\n'
)


class NodeProcess:
    """A started process; output in files ``<log_dir>/<name>.stdout|.stderr``."""

    def __init__(self, name: str, argv: Sequence[str], env: Mapping[str, str],
                 log_dir: Path, cwd: Optional[os.PathLike] = None,
                 die_with_parent: bool = True):
        self.name = name
        self.argv = [str(a) for a in argv]
        self.stdout_path = Path(log_dir, f'{name}.stdout')
        self.stderr_path = Path(log_dir, f'{name}.stderr')
        cmd = list(self.argv)
        if die_with_parent:
            # SIGKILL when the (thread of the) process that started it dies:
            # a killed pytest leaves no node behind to answer the next run.
            cmd = [sys.executable, '-c', _PDEATHSIG_EXEC, str(os.getpid())] + cmd
        with open(self.stdout_path, 'wb') as out, open(self.stderr_path, 'wb') as err:
            self.popen = subprocess.Popen(
                cmd, stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                env=dict(env), cwd=cwd, start_new_session=True)
        self.pid = self.popen.pid
        self._leftovers_killed = False

    # -- state and output ---------------------------------------------------

    @property
    def returncode(self) -> Optional[int]:
        return self.popen.poll()

    def is_running(self) -> bool:
        return self.popen.poll() is None

    def read_stdout(self) -> str:
        return self.stdout_path.read_text(errors='replace')

    def read_stderr(self) -> str:
        return self.stderr_path.read_text(errors='replace')

    def output(self) -> str:
        """stdout and stderr so far (for assertion messages)."""
        return (f'--- {self.name} stdout ---\n{self.read_stdout()}'
                f'--- {self.name} stderr ---\n{self.read_stderr()}')

    def wait_for_output(self, pattern: str, timeout: float,
                        stream: str = 'both') -> Optional[re.Match]:
        """Poll the output files until ``pattern`` (regex) appears; None on
        timeout or when the process exits without printing it."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        while True:
            text = {'stdout': self.read_stdout, 'stderr': self.read_stderr}.get(
                stream, lambda: self.read_stdout() + self.read_stderr())()
            m = rx.search(text)
            if m or not self.is_running() or time.monotonic() >= deadline:
                return m
            time.sleep(0.05)

    # -- ending -------------------------------------------------------------

    def _result(self) -> ProcessResult:
        return ProcessResult(self.popen.returncode, self.read_stdout(), self.read_stderr())

    def wait(self, timeout: float) -> ProcessResult:
        """Wait for the process to exit by itself; TimeoutError (with its
        output) if it is still running after ``timeout`` seconds."""
        try:
            self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise TimeoutError(
                f'{self.name} (pid {self.pid}) still running after {timeout} s\n'
                + self.output()) from None
        self._kill_leftovers()
        return self._result()

    def send_signal(self, sig: int) -> None:
        if self.popen.poll() is None:
            try:
                os.killpg(self.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, grace: float = 5.0, sig: int = signal.SIGINT) -> ProcessResult:
        """SIGINT (default) to the process group, SIGKILL after ``grace`` s."""
        if self.popen.poll() is None:
            self.send_signal(sig)
            try:
                self.popen.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                self.send_signal(signal.SIGKILL)
                self.popen.wait(timeout=10)
            self._kill_leftovers()
        return self._result()

    def _kill_leftovers(self) -> None:
        """SIGKILL children left in the process group, right after the leader
        was reaped (once: later, the group ID could belong to someone else)."""
        if self._leftovers_killed:
            return
        self._leftovers_killed = True
        try:
            os.killpg(self.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass

    def __repr__(self) -> str:
        return f'<NodeProcess {self.name} pid={self.pid} rc={self.returncode}>'


class ProcessGroup:
    """All processes of one test graph; ``stop_all`` ends every one of them."""

    def __init__(self, log_dir: os.PathLike, env: Mapping[str, str]):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(env)
        self.processes: list[NodeProcess] = []

    def _unique_name(self, name: str) -> str:
        return f'{len(self.processes):02d}_{re.sub(r"[^A-Za-z0-9_.-]", "_", name)}'

    def start_process(self, argv: Sequence[str], env: Optional[Mapping[str, str]] = None,
                      name: Optional[str] = None, cwd: Optional[os.PathLike] = None,
                      die_with_parent: bool = True) -> NodeProcess:
        """Start any command (e.g. ``[sys.executable, '-c', CODE]``) in the graph's
        environment (or ``env``)."""
        proc = NodeProcess(self._unique_name(name or Path(str(argv[0])).name), argv,
                           self.env if env is None else env, self.log_dir, cwd=cwd,
                           die_with_parent=die_with_parent)
        self.processes.append(proc)
        return proc

    def start_node(self, executable: str, package: str = 'mems_gyro_nodes',
                   args: Sequence[str] = (), env: Optional[Mapping[str, str]] = None,
                   name: Optional[str] = None, **kwargs) -> NodeProcess:
        """Start ``<prefix>/lib/<package>/<executable> [args]``, like
        ``ros2 run <package> <executable> [args]``."""
        use_env = self.env if env is None else env
        exe = find_executable(package, executable, use_env)
        return self.start_process([str(exe), *args], env=use_env,
                                  name=name or executable, **kwargs)

    def stop_all(self, grace: float = 5.0) -> list[ProcessResult]:
        """SIGINT every running process at once, SIGKILL what is left after
        ``grace`` seconds."""
        for p in self.processes:
            p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace
        for p in self.processes:
            try:
                p.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        return [p.stop(grace=2.0, sig=signal.SIGKILL) for p in self.processes]

    def report(self, tail_lines: int = 30) -> str:
        """Exit codes and output tails, for a failing test's report."""
        parts = []
        for p in self.processes:
            parts.append(f'=== {p.name}: {" ".join(p.argv)}  (pid {p.pid}, '
                         f'rc {p.returncode})')
            for label, path in (('stdout', p.stdout_path), ('stderr', p.stderr_path)):
                try:
                    lines = path.read_text(errors='replace').splitlines()
                except OSError:
                    lines = []
                if lines:
                    parts.append(f'--- {label} (last {tail_lines} lines of {path})')
                    parts.extend(lines[-tail_lines:])
        return '\n'.join(parts)


# ---------------------------------------------------------------------------
# Fast DDS shared memory
# ---------------------------------------------------------------------------

# shm_snapshot, shm_files_of, cleanup_shm: mems_gyro_tools.ros_sandbox (imported above)


# ---------------------------------------------------------------------------
# rclpy probe
# ---------------------------------------------------------------------------

class RclpyProbe:
    """An rclpy node in the test process, on its own Context and executor.

    ``rclpy.init(context=..., domain_id=...)`` overrides ROS_DOMAIN_ID; the
    discovery range and RMW still come from the process environment (the
    ``ros_domain`` fixture sets them).
    """

    def __init__(self, domain_id: int, name: str = 'test_probe', namespace: str = ''):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self._rclpy = rclpy
        self.domain_id = domain_id
        from rclpy.signals import SignalHandlerOptions

        self.context = Context()
        # no rclpy signal handlers: Ctrl-C stays pytest's
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            self.node = rclpy.create_node(name, namespace=namespace, context=self.context)
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
        except Exception:
            self.context.try_shutdown()
            raise

    def spin_once(self, timeout_sec: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=timeout_sec)

    def spin_until(self, predicate: Callable[[], bool], timeout: float,
                   period: float = 0.05) -> bool:
        """Pump the executor until ``predicate()`` is true; False on timeout."""
        deadline = time.monotonic() + timeout
        while True:
            if predicate():
                return True
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return bool(predicate())
            self.executor.spin_once(timeout_sec=min(period, remaining))

    def spin_for(self, seconds: float, period: float = 0.05) -> None:
        deadline = time.monotonic() + seconds
        while (remaining := deadline - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(period, remaining))

    def subscribe(self, msg_type, topic: str, qos=10,
                  callback: Optional[Callable] = None) -> list:
        """Subscribe and return the list every received message is appended to."""
        received: list = []

        def _cb(msg):
            received.append(msg)
            if callback is not None:
                callback(msg)

        self.node.create_subscription(msg_type, topic, _cb, qos)
        return received

    def publisher(self, msg_type, topic: str, qos=10):
        return self.node.create_publisher(msg_type, topic, qos)

    def wait_for_subscribers(self, publisher, count: int = 1, timeout: float = 10.0) -> bool:
        return self.spin_until(lambda: publisher.get_subscription_count() >= count, timeout)

    def wait_for_publishers(self, topic: str, count: int = 1, timeout: float = 10.0) -> bool:
        return self.spin_until(lambda: self.node.count_publishers(topic) >= count, timeout)

    def shutdown(self) -> None:
        if self.context is None:
            return
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            self.context.try_shutdown()
            self.context = None

    def __enter__(self) -> 'RclpyProbe':
        return self

    def __exit__(self, *exc) -> None:
        self.shutdown()


def python_command(code: str) -> list[str]:
    """argv running ``code`` with this interpreter (the venv's, in make test)."""
    return [sys.executable, '-c', code]
