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
Start node executables as processes, the way ``ros2 run`` would, and stop every one of them.

The pip installation has no ros2cli and no launch: ``find_executable`` finds
``<prefix>/lib/<package>/<executable>`` through AMENT_PREFIX_PATH, checking
the package's ament index entry like ``ros2 run``; ``ros_args`` builds the
``--ros-args`` a user would type. Each process writes its stdout and stderr
to files, runs in a process group of its own, and gets a parent-death
SIGKILL, so that nothing outlives a killed test, demo or bench; ``stop_all``
sends SIGINT, then SIGKILL after a grace period, to every group.

The parent-death signal follows the *thread* that started the process:
start processes from the main thread (or pass ``die_with_parent=False``).
A node is expected to exit 0 on SIGINT.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time
from typing import Dict, List, Mapping, Optional, Sequence

#: The four nodes of one gyro's graph, in start order.
GRAPH_NODES = ('scenario', 'plant', 'force_balance', 'adaptive_addon')


def find_executable(package: str, executable: str,
                    env: Optional[Mapping[str, str]] = None) -> Path:
    """
    ``<prefix>/lib/<package>/<executable>`` of the first prefix indexing the package.

    Searches AMENT_PREFIX_PATH of ``env`` (default os.environ) as ``ros2 run``
    does; a clear error when the workspace is not sourced, the package is
    unknown, or it has no such executable (with the ones it has).
    """
    env = os.environ if env is None else env
    prefixes = [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if not prefixes:
        raise RuntimeError(
            'AMENT_PREFIX_PATH is not set: build the workspace and run in it '
            '(make build, then scripts/with_ws ...)')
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


def param_arg(name: str, value) -> str:
    """``name:=value`` text that ROS 2 parses back to the same type (doubles keep a point)."""
    if isinstance(value, bool):
        text = 'true' if value else 'false'
    elif isinstance(value, float):
        text = repr(value) if math.isfinite(value) else str(value)
        mantissa, e, exponent = text.partition('e')
        if '.' not in mantissa and 'n' not in mantissa:
            # YAML 1.1 (rcl's parser) reads 2e-05 as a string: a double needs its point
            text = mantissa + '.0' + e + exponent
    elif isinstance(value, (list, tuple)):
        text = '[' + ', '.join(param_arg('x', v).split(':=', 1)[1] for v in value) + ']'
    else:
        text = str(value)
    return f'{name}:={text}'


def ros_args(params_file: Optional[os.PathLike] = None,
             overrides: Optional[Mapping[str, object]] = None,
             namespace: Optional[str] = None) -> List[str]:
    """``--ros-args`` of a node: namespace remap, params file, then ``-p`` overrides."""
    args = ['--ros-args']
    if namespace:
        args += ['-r', f'__ns:={namespace}']
    if params_file:
        args += ['--params-file', str(params_file)]
    for key, value in (overrides or {}).items():
        args += ['-p', param_arg(key, value)]
    return args


def params_file(name: str = 'r1_paper.yaml') -> str:
    """
    Find a parameter file of the workspace, ``config/<name>``, as a user would type it.

    From the workspace's root (where make runs), the relative
    ``config/<name>``; elsewhere the copy installed into
    ``share/mems_gyro_nodes/config``.
    """
    local = os.path.join('config', name)
    if os.path.isfile(local):
        return local
    try:
        from ament_index_python.packages import get_package_share_directory
        return os.path.join(get_package_share_directory('mems_gyro_nodes'), 'config', name)
    except (ImportError, LookupError, OSError):
        return local


def python_command(code: str) -> List[str]:
    """Argv running ``code`` with this interpreter (the venv's, in the workspace)."""
    return [sys.executable, '-c', code]


@dataclasses.dataclass
class ProcessResult:
    """Exit code and output of an ended process."""

    returncode: int
    stdout: str
    stderr: str

    @property
    def output(self) -> str:
        """Stdout, then stderr."""
        return self.stdout + self.stderr


# Runs argv[2:] (exec, same PID) with PR_SET_PDEATHSIG=SIGKILL. A Python
# trampoline rather than `setpriv --pdeathsig` (which did not take effect here,
# util-linux 2.38) or preexec_fn (unsafe with the DDS threads of an rclpy parent).
_PDEATHSIG_EXEC = (
    'import ctypes, os, signal, sys\n'
    'ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)\n'
    'if os.getppid() != int(sys.argv[1]):\n'
    '    sys.exit("parent exited before the node started")\n'
    'os.execvp(sys.argv[2], sys.argv[2:])\n'
)


class NodeProcess:
    """A started process; its output in ``<log_dir>/<stem>.stdout`` and ``.stderr``."""

    def __init__(self, name: str, argv: Sequence[str], env: Mapping[str, str],
                 log_dir: os.PathLike, stem: Optional[str] = None,
                 cwd: Optional[os.PathLike] = None, die_with_parent: bool = True):
        self.name = name
        self.argv = [str(a) for a in argv]
        stem = stem or re.sub(r'[^A-Za-z0-9_.-]', '_', name)
        self.stdout_path = Path(log_dir, f'{stem}.stdout')
        self.stderr_path = Path(log_dir, f'{stem}.stderr')
        cmd = list(self.argv)
        if die_with_parent:
            # SIGKILL when the (thread of the) process that started it dies:
            # a killed parent leaves no node behind to answer the next run.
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
        """Exit code, None while it runs."""
        return self.popen.poll()

    def is_running(self) -> bool:
        """Whether the process has not exited yet."""
        return self.popen.poll() is None

    def read_stdout(self) -> str:
        """Everything it printed on stdout so far."""
        return self.stdout_path.read_text(errors='replace')

    def read_stderr(self) -> str:
        """Everything it printed on stderr so far (where the ROS log goes)."""
        return self.stderr_path.read_text(errors='replace')

    def log_text(self) -> str:
        """Stdout, then stderr, as they are (for parsing log lines)."""
        return self.read_stdout() + self.read_stderr()

    def output(self) -> str:
        """Stdout and stderr so far under headers (for assertion and error messages)."""
        return (f'--- {self.name} stdout ({self.stdout_path}) ---\n{self.read_stdout()}'
                f'--- {self.name} stderr ({self.stderr_path}) ---\n{self.read_stderr()}')

    def wait_for_output(self, pattern: str, timeout: float,
                        stream: str = 'both') -> Optional[re.Match]:
        """Poll the output until ``pattern`` (regex) appears; None on timeout or exit before."""
        rx = re.compile(pattern)
        read = {'stdout': self.read_stdout, 'stderr': self.read_stderr}.get(stream, self.log_text)
        deadline = time.monotonic() + timeout
        while True:
            m = rx.search(read())
            if m or not self.is_running() or time.monotonic() >= deadline:
                return m
            time.sleep(0.05)

    # -- ending -------------------------------------------------------------

    def _result(self) -> ProcessResult:
        return ProcessResult(self.popen.returncode, self.read_stdout(), self.read_stderr())

    def wait(self, timeout: float) -> ProcessResult:
        """Wait for the process to exit by itself; TimeoutError, with its output, on timeout."""
        try:
            self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise TimeoutError(
                f'{self.name} (pid {self.pid}) still running after {timeout} s\n'
                + self.output()) from None
        self._kill_leftovers()
        return self._result()

    def send_signal(self, sig: int) -> None:
        """Signal the process group, if the process still runs."""
        if self.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):   # it ended just now
                os.killpg(self.pid, sig)

    def stop(self, grace: float = 5.0, sig: int = signal.SIGINT) -> ProcessResult:
        """Send ``sig`` (SIGINT) to the process group, SIGKILL after ``grace`` seconds."""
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
        """
        SIGKILL children left in the group right after the leader was reaped, once.

        Later, the group ID could belong to someone else.
        """
        if self._leftovers_killed:
            return
        self._leftovers_killed = True
        with contextlib.suppress(ProcessLookupError, PermissionError):   # nothing left
            os.killpg(self.pid, signal.SIGKILL)

    def __repr__(self) -> str:
        return f'<NodeProcess {self.name} pid={self.pid} rc={self.returncode}>'


class ProcessGroup:
    """All processes of one graph (or bench case); ``stop_all`` ends every one of them."""

    def __init__(self, log_dir: os.PathLike, env: Optional[Mapping[str, str]] = None):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ if env is None else env)
        self.processes: List[NodeProcess] = []
        self.created = time.time()    # anything its processes wrote is younger

    def start_process(self, argv: Sequence[str], env: Optional[Mapping[str, str]] = None,
                      name: Optional[str] = None, cwd: Optional[os.PathLike] = None,
                      die_with_parent: bool = True) -> NodeProcess:
        """Start any command (e.g. ``python_command(CODE)``) in the group's environment."""
        name = name or Path(str(argv[0])).name
        stem = f'{len(self.processes):02d}_{re.sub(r"[^A-Za-z0-9_.-]", "_", name)}'
        proc = NodeProcess(name, argv, self.env if env is None else env, self.log_dir,
                           stem=stem, cwd=cwd, die_with_parent=die_with_parent)
        self.processes.append(proc)
        return proc

    def start_node(self, executable: str, package: str = 'mems_gyro_nodes',
                   args: Sequence[str] = (), env: Optional[Mapping[str, str]] = None,
                   name: Optional[str] = None, **kwargs) -> NodeProcess:
        """Start ``<prefix>/lib/<package>/<executable> [args]``, like ``ros2 run``."""
        use_env = self.env if env is None else env
        exe = find_executable(package, executable, use_env)
        return self.start_process([str(exe), *args], env=use_env,
                                  name=name or executable, **kwargs)

    def start_graph(self, args: Sequence[str], nodes: Sequence[str] = GRAPH_NODES,
                    env: Optional[Mapping[str, str]] = None,
                    prefix: str = '') -> List[NodeProcess]:
        """Start one gyro's node processes with the same ``args``, named ``prefix + node``."""
        return [self.start_node(n, args=args, env=env, name=prefix + n) for n in nodes]

    # -- state ---------------------------------------------------------------

    def poll(self) -> Dict[str, Optional[int]]:
        """Exit code of every process by name (None: running)."""
        return {p.name: p.returncode for p in self.processes}

    def running(self) -> bool:
        """Whether any process still runs."""
        return any(p.is_running() for p in self.processes)

    def failed(self) -> List[NodeProcess]:
        """List the processes that exited with a code other than 0."""
        return [p for p in self.processes if p.returncode not in (None, 0)]

    def wait_all(self, timeout: float, period: float = 0.05) -> Dict[str, Optional[int]]:
        """Wait up to ``timeout`` seconds for every process to exit; their codes."""
        end = time.monotonic() + timeout
        while self.running() and time.monotonic() < end:
            time.sleep(period)
        return self.poll()

    # -- ending --------------------------------------------------------------

    def stop_all(self, grace: float = 5.0) -> List[ProcessResult]:
        """SIGINT every running process at once, SIGKILL what is left after ``grace`` seconds."""
        for p in self.processes:
            p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace
        for p in self.processes:
            with contextlib.suppress(subprocess.TimeoutExpired):   # killed below
                p.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
        return [p.stop(grace=2.0, sig=signal.SIGKILL) for p in self.processes]

    def report(self, tail_lines: int = 30) -> str:
        """Exit codes and output tails, for a failing test's or run's report."""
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
