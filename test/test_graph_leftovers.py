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
Nothing left behind: after a killed node, no project process and no Fast DDS file of a dead one.

On the default LOCALHOST range the nodes use no shared memory at all
(``mems_gyro_nodes.dds_profile``): a killed node leaves no file in
/dev/shm. With ``MEMS_GYRO_DDS_TRANSPORT=shm`` shared memory is back; the
survivors then leave by themselves (exit 1) and remove their own files, and
the killed node's files stay until ``clean_shm`` (the command demo and
bench call) removes them, which removes nothing a live process uses. A
graph started by hand and interrupted (Ctrl-C: SIGINT to every node) leaves
nothing at all, without ``clean_shm``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time

from graph_cases import args_for, NODES
from mems_gyro_nodes import dds_profile
from mems_gyro_testing import find_executable, shm_files_of, shm_in_use, shm_snapshot
from test_graph_faults import _wait_running

#: the run of the tests below: long enough to be killed or interrupted mid-run
RUNNING = {'duration_s': 1.0, 'noise.enabled': False, 'loop_timeout_s': 60.0,
           'wait_for_observers': 0}


def _files(names, of):
    """Segments and port files among ``names`` (their ``_el`` locks and semaphores go with them)."""
    return {n for n in names & of if not n.endswith('_el') and not n.startswith('sem.')}


def _group_alive(pid: int) -> bool:
    try:
        os.killpg(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _killed_plant_run(graph, probe, env=None) -> dict:
    """Run the graph, SIGKILL the plant mid-run, wait for every survivor to leave on its own."""
    procs = {n: graph.start_node(n, args=args_for(RUNNING), env=env) for n in NODES}
    _wait_running(probe, graph)
    files = {n: shm_files_of(p.pid) for n, p in procs.items()}
    procs['plant'].send_signal(signal.SIGKILL)
    assert probe.spin_until(lambda: all(p.returncode is not None for p in procs.values()), 30), \
        graph.report()
    for p in procs.values():
        p.wait(10)
        assert not _group_alive(p.pid), f'{p.name}: a process of its group is still running'
    assert [procs[n].returncode for n in NODES] == [1, -signal.SIGKILL, 1, 1], graph.report()
    return files


def test_the_nodes_use_no_shared_memory_and_a_killed_one_leaves_no_file(graph, probe):
    """LOCALHOST over UDP loopback: not one Fast DDS file in /dev/shm belongs to a node."""
    files = _killed_plant_run(graph, probe)
    # what each node mapped mid-run: nothing of Fast DDS, so the killed one can leave nothing
    # (the probe, in this process, runs on shared memory: its files are the sandbox's to clean)
    for name, mapped in files.items():
        assert not {f for f in mapped if f.startswith(('fastdds', 'fastrtps', 'sem.fastdds'))}, \
            (name, sorted(mapped))


def test_after_a_killed_node_clean_shm_removes_what_it_left(graph, probe, ros_domain):
    """Shared memory on (MEMS_GYRO_DDS_TRANSPORT=shm): clean_shm removes the dead node's files."""
    before = shm_snapshot()
    env = {**ros_domain.env, dds_profile.TRANSPORT_ENV: 'shm'}
    plant_files = _killed_plant_run(graph, probe, env)['plant'] - before
    assert plant_files, 'with shared memory the plant maps Fast DDS files'
    left = (shm_snapshot() - before) & plant_files
    assert left, 'SIGKILL leaves the killed participant files behind'
    # a live participant that talked to the dead one keeps its segment mapped: the probe here
    probe.shutdown()
    ownerless = _files(shm_snapshot() - before, plant_files) - shm_in_use()
    exe = str(find_executable('mems_gyro_testing', 'clean_shm', ros_domain.env))
    said = ''
    for _ in range(5):    # a participant being destroyed may still map a file for a moment
        r = subprocess.run([exe, '--min-age', '0'], env=ros_domain.env, capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 0, r.stdout + r.stderr
        said += r.stdout
        still = _files(shm_snapshot() - before, plant_files)
        if not still - shm_in_use():
            break
        time.sleep(0.5)
    removed = ' '.join(line.split(': ', 2)[-1] for line in said.splitlines()
                       if line.startswith('clean_shm: removed '))
    for name in ownerless:
        assert name in removed.split(), (name, said)     # it removed them, and names them
    assert not still - shm_in_use(), f'left without a live owner: {sorted(still - shm_in_use())}'


def test_graph_interrupted_by_hand_leaves_no_process_and_no_file(graph, probe, ros_domain):
    """Shared memory on (MEMS_GYRO_DDS_TRANSPORT=shm): there are files the nodes must remove."""
    before = shm_snapshot()
    env = {**ros_domain.env, dds_profile.TRANSPORT_ENV: 'shm'}
    procs = {n: graph.start_node(n, args=args_for(RUNNING), env=env) for n in NODES}
    _wait_running(probe, graph)
    theirs = set().union(*(shm_files_of(p.pid) for p in procs.values())) - before
    assert theirs, 'the nodes map Fast DDS files'
    for p in procs.values():             # Ctrl-C in the terminal: every node of the group
        p.send_signal(signal.SIGINT)
    assert probe.spin_until(lambda: all(p.returncode is not None for p in procs.values()), 30), \
        graph.report()
    for p in procs.values():
        p.wait(10)
        assert not _group_alive(p.pid), f'{p.name}: a process of its group is still running'
    # interrupted (130); a node whose peer left first may have stopped on the lost peer (1)
    assert all(procs[n].returncode in (130, 1) for n in NODES), graph.report()
    assert any(procs[n].returncode == 130 for n in NODES), graph.report()
    for _ in range(10):    # a participant being destroyed may still map a file for a moment
        left = (theirs & shm_snapshot()) - shm_in_use()
        if not left:
            break
        probe.spin_for(0.3)
    assert not left, f'left by the interrupted run without a live owner: {sorted(left)}'
