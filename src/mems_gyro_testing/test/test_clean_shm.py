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
``clean_shm`` removes what a killed participant left in /dev/shm, and only that.

Two rclpy talkers, each in a domain of its own (a peer in the same domain
maps a participant's segment too, and keeps it mapped until it notices the
death); one is SIGKILLed (its Fast DDS files stay behind, ownerless), the
other lives on, heard by this process. The installed command, run the way
a user runs it (``<prefix>/lib/mems_gyro_testing/clean_shm``, as
``scripts/ros2run`` does), at once after the kill (``--min-age 0``: other
runs' clean-ups on a shared machine race for the same files), first with
``--dry-run`` (names the dead one's files, removes nothing; with a large
``--min-age`` it names none of them), then for real: the dead one's files are gone, every
file of the live one is still there and it still publishes.
"""

import signal
import subprocess

from harness_testlib import start_talker
import mems_gyro_testing as harness
from mems_gyro_testing import shm
from std_msgs.msg import String


def _fastdds(names):
    return {n for n in names if n.startswith(('fastdds_', 'fastrtps_', 'sem.fastdds_'))}


def _clean_shm(*args, env):
    exe = harness.find_executable('mems_gyro_testing', 'clean_shm', env)
    res = subprocess.run([str(exe), *args], env=env, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stdout + res.stderr
    return res.stdout


def _ownerless(names):
    """
    Segments of ``names`` that no live process maps, holds open or keeps locked.

    Only the participant's own segment and its domain's ports: a port below
    7400 is shared by every domain, and a participant starting in any run on
    the machine may open (and own) it again at any moment.
    """
    in_use = shm.shm_in_use()
    return {n for n in names if not n.endswith('_el') and not n.startswith('sem.')
            and not shm.shared_port(n) and n not in in_use and f'{n}_el' not in in_use}


def _leave_stale_files(graph, make_domain, attempt):
    """Start a talker in a domain of its own, SIGKILL it; the segments it left, ownerless."""
    before = shm.shm_snapshot()
    dead = start_talker(graph, 'clean_dead', 'dead', env=make_domain().env,
                        name=f'dead{attempt}')
    assert dead.wait_for_output('talker up', timeout=30), dead.output()
    owned = _fastdds(shm.shm_files_of(dead.pid)) - before
    assert owned, 'a participant maps Fast DDS files'
    dead.stop(sig=signal.SIGKILL)
    assert dead.returncode == -signal.SIGKILL
    return _ownerless(owned) & shm.shm_snapshot()


def test_stale_participant_files_removed_live_ones_kept(graph, probe, make_domain, ros_domain):
    live = start_talker(graph, 'clean_live', 'live', name='live')
    assert live.wait_for_output('talker up', timeout=30), live.output()
    heard = probe.subscribe(String, 'clean_live')
    assert probe.spin_until(lambda: len(heard) >= 2, timeout=30), live.output()
    live_files = _fastdds(shm.shm_files_of(live.pid))
    assert live_files, 'a participant maps Fast DDS files'
    # On a shared machine another run's clean-up (every test's teardown, a few
    # seconds apart while a suite runs; or a starting Fast DDS participant,
    # which reclaims dead ports) may remove the stale files first: then kill
    # another one. The command runs at once, with --min-age 0, to narrow
    # that window; the age guard itself is checked on the same files.
    for attempt in range(8):
        stale = _leave_stale_files(graph, make_domain, attempt)
        if stale:
            break
    assert stale, 'SIGKILL leaves its segments behind'

    young = _clean_shm('--dry-run', '--min-age', '1e9', env=ros_domain.env)
    assert not (stale & set(young.split())), 'files younger than --min-age are kept'
    listed = _clean_shm('--dry-run', '--min-age', '0', env=ros_domain.env)
    now = shm.shm_snapshot()
    assert 'would remove' in listed or not (stale & now), listed
    assert not (live_files & set(listed.split())), listed
    # each stale file is named, unless a concurrent clean-up took it meanwhile
    assert all(n in listed.split() or n not in now for n in stale), (listed, stale)

    out = _clean_shm('--min-age', '0', env=ros_domain.env)
    left = shm.shm_snapshot()
    assert not (stale & left), out
    assert live_files <= left, f'a live participant lost {sorted(live_files - left)}: {out}'
    n = len(heard)
    assert probe.spin_until(lambda: len(heard) >= n + 3, timeout=30), 'the live one publishes on'
    assert live.is_running()


def test_nothing_to_clean_says_so_and_exits_0(ros_domain):
    out = _clean_shm('--min-age', '1e9', env=ros_domain.env)
    assert 'no Fast DDS file without a live owner' in out
    exe = harness.find_executable('mems_gyro_testing', 'clean_shm', ros_domain.env)
    res = subprocess.run([str(exe), '--min-age', '-1'], capture_output=True, text=True,
                         env=ros_domain.env, timeout=60)
    assert res.returncode == 2 and '--min-age must be >= 0' in res.stderr
