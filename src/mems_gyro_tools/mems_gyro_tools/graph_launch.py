"""Start the graph's node executables as processes, the way ``ros2 run`` would.

The pip installation has no ros2cli and no launch; this finds
``<prefix>/lib/<package>/<executable>`` through AMENT_PREFIX_PATH, passes the
same ``--ros-args`` a user would type, and keeps the processes' output in log
files.  Used by ``demo`` and ``bench``; tests use their own harness.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from typing import Dict, List, Mapping, Optional, Sequence

GRAPH_NODES = ('scenario', 'plant', 'force_balance', 'adaptive_addon')


def find_executable(package: str, name: str) -> str:
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        path = os.path.join(prefix, 'lib', package, name)
        if prefix and os.access(path, os.X_OK):
            return path
    raise FileNotFoundError(f'no executable {name!r} of package {package!r} on AMENT_PREFIX_PATH '
                            '(build the workspace and source install/setup.bash, or use scripts/with_ws)')


def param_arg(name: str, value) -> str:
    """``-p`` value text that ROS 2 parses back to the same type (doubles keep their point)."""
    if isinstance(value, bool):
        text = 'true' if value else 'false'
    elif isinstance(value, float):
        text = repr(value) if math.isfinite(value) else str(value)
        if 'e' not in text and '.' not in text and 'n' not in text:
            text += '.0'
    elif isinstance(value, (list, tuple)):
        text = '[' + ', '.join(param_arg('x', v).split(':=', 1)[1] for v in value) + ']'
    else:
        text = str(value)
    return f'{name}:={text}'


def ros_args(params_file: Optional[str], overrides: Mapping[str, object] = None,
             namespace: Optional[str] = None) -> List[str]:
    args = ['--ros-args']
    if namespace:
        args += ['-r', f'__ns:={namespace}']
    if params_file:
        args += ['--params-file', params_file]
    for k, v in (overrides or {}).items():
        args += ['-p', param_arg(k, v)]
    return args


@dataclass
class NodeProcess:
    name: str
    popen: subprocess.Popen
    log_path: str

    def output(self) -> str:
        try:
            with open(self.log_path, encoding='utf-8', errors='replace') as f:
                return f.read()
        except OSError:
            return ''


@dataclass
class GraphProcesses:
    """The node processes of one gyro graph."""

    log_dir: str
    processes: List[NodeProcess] = field(default_factory=list)

    def start(self, executable: str, args: Sequence[str], package: str = 'mems_gyro_nodes',
              env: Optional[Mapping[str, str]] = None, tag: str = '') -> NodeProcess:
        os.makedirs(self.log_dir, exist_ok=True)
        path = find_executable(package, executable)
        log = os.path.join(self.log_dir, f'{tag}{executable}.log')
        f = open(log, 'w', encoding='utf-8')
        p = subprocess.Popen([path, *args], stdout=f, stderr=subprocess.STDOUT, env=dict(env or os.environ),
                             start_new_session=True)
        f.close()
        proc = NodeProcess(tag + executable, p, log)
        self.processes.append(proc)
        return proc

    def start_graph(self, params_file: str, overrides: Mapping[str, object] = None,
                    namespace: Optional[str] = None, nodes: Sequence[str] = GRAPH_NODES,
                    env: Optional[Mapping[str, str]] = None) -> None:
        args = ros_args(params_file, overrides, namespace)
        tag = (namespace.strip('/').replace('/', '_') + '.') if namespace else ''
        for n in nodes:
            self.start(n, args, env=env, tag=tag)

    def poll(self) -> Dict[str, Optional[int]]:
        return {p.name: p.popen.poll() for p in self.processes}

    def running(self) -> bool:
        return any(code is None for code in self.poll().values())

    def failed(self) -> List[NodeProcess]:
        return [p for p in self.processes if p.popen.poll() not in (None, 0)]

    def wait(self, timeout_s: float) -> Dict[str, Optional[int]]:
        end = time.monotonic() + timeout_s
        while self.running() and time.monotonic() < end:
            time.sleep(0.05)
        return self.poll()

    def stop(self, grace_s: float = 5.0) -> None:
        """SIGINT every process still running, SIGKILL what is left after ``grace_s``."""
        for p in self.processes:
            if p.popen.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.popen.pid, signal.SIGINT)
        end = time.monotonic() + grace_s
        for p in self.processes:
            try:
                p.popen.wait(timeout=max(0.0, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.popen.pid, signal.SIGKILL)
                p.popen.wait()
