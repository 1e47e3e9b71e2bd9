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

"""Case 1, the ceiling: the bare two-process (or in-process) ping-pong, CPU time included."""

from __future__ import annotations

import json
import os
import sys
from typing import List, Optional, Tuple

from mems_gyro_testing import ProcessGroup

from . import native_stacks
from .config import PINGPONG_VARIANTS, sandbox, Sizes
from .procfs import sample_cpu
from .stats import cpu_over

PINGPONG_MODULE = 'mems_gyro_bench.pingpong'


def pingpong_args(variant: str, role: Optional[str], sizes: Sizes) -> List[str]:
    """Arguments of one side (``ping``, ``pong``, or None: in one process) of a variant."""
    args, inproc = PINGPONG_VARIANTS[variant]
    args = (['--inprocess'] if inproc else ['--role', role]) + list(args)
    if role != 'pong':
        args += ['--duration', str(sizes.pingpong_s), '--warmup', str(sizes.pingpong_warmup)]
    return args


def pingpong_commands(variant: str, sizes: Sizes) -> str:
    """Write the shell command of a variant, as the report gives it."""
    prog = f'python -m {PINGPONG_MODULE}'
    if PINGPONG_VARIANTS[variant][1]:
        return f'{prog} {" ".join(pingpong_args(variant, None, sizes))}'
    return (f'{prog} {" ".join(pingpong_args(variant, "pong", sizes))} & '
            f'{prog} {" ".join(pingpong_args(variant, "ping", sizes))}')


def run_pingpong(variant: str, sizes: Sizes, log_dir: str) -> Tuple[float, float]:
    """(round trips per second, CPU microseconds per round trip of both sides) of a variant."""
    inproc = PINGPONG_VARIANTS[variant][1]
    with sandbox() as box:
        group = ProcessGroup(os.path.join(log_dir, f'pingpong_{variant}'), box.env())
        try:
            if not inproc:
                group.start_process([sys.executable, '-m', PINGPONG_MODULE,
                                     *pingpong_args(variant, 'pong', sizes)], name='pong')
            ping = group.start_process(
                [sys.executable, '-m', PINGPONG_MODULE,
                 *pingpong_args(variant, None if inproc else 'ping', sizes)],
                name='pingpong' if inproc else 'ping')
            series = sample_cpu(group.processes, lambda: not ping.is_running(),
                                limit_s=120 + sizes.pingpong_s, period_s=0.1)
            if ping.is_running():
                raise RuntimeError(f'ping-pong {variant} timed out\n{group.report()}')
            if ping.returncode != 0:
                raise RuntimeError(
                    native_stacks.failure(f'ping-pong {variant}', group.poll(), group) + '\n'
                    + group.report())
            line = [ln for ln in ping.read_stdout().splitlines() if ln.startswith('{')][-1]
            res = json.loads(line)
            group.wait_all(15.0)
        finally:
            group.stop_all()
    cpu = cpu_over(series, res['start_epoch_s'], res['end_epoch_s'])
    n = res['round_trips']
    return float(res['round_trips_per_s']), 1e6 * cpu / n if n else float('nan')
