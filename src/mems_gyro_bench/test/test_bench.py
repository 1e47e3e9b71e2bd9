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
`make bench` cannot rot: its machinery on tiny sizes (no timing is asserted).

``bench --quick`` runs every case once with tiny sizes: the ping-pongs, the
four-process and the composed graph, the engine and the ensemble, K = 1, 2
gyros, gyro_sensor with its consumer, the memory run with the recorder, and
both profiles (and, with ``--baseline HEAD``, the before/after case against
a build of HEAD in its own tree); the report must
hold every section, name no absolute path of the machine, and come out the
same from ``bench --render``. Only that it ran and what it wrote are
checked, never how fast anything was.
"""

import json
import os
from pathlib import Path
import subprocess
import sys

from mems_gyro_bench import config, graph_case
from mems_gyro_testing import cleanup_shm, shm_snapshot
import pytest

REPO = Path(__file__).resolve().parents[3]


def _bench(*args, cwd=REPO, timeout=560):
    return subprocess.run([sys.executable, '-m', 'mems_gyro_bench', *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=str(cwd),
                          stdin=subprocess.DEVNULL)


@pytest.mark.timeout(600)
def test_bench_quick_writes_every_section(tmp_path):
    out = tmp_path / 'BENCHMARKS.md'
    before = shm_snapshot()
    try:
        # from the workspace, as make bench runs it; the default parameter file
        res = _bench('--quick', '--full', '--quiet', '--out', out, '--logs', tmp_path / 'logs')
    finally:
        cleanup_shm(before)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-5000:]
    text = out.read_text()
    for needle in ('## Machine', '## Method', '### Commands', '## Results', '### 7. Memory',
                   '## Profile: composed graph', '## Profile: reference engine',
                   '## Per-round values', 'graph / tuned ping-pong', 'graph / default ping-pong',
                   'composed / in-process ping-pong', 'plain engine / four-process graph',
                   'compiled engine / four-process graph', 'M=4 compiled', 'K=2 aggregate / K=1',
                   'Fast DDS', 'nproc', 'python -m mems_gyro_bench.pingpong --role ping',
                   'gyro_sensor, one axis, imu/data_raw at 200 Hz: real-time factor',
                   'gyro_sensor, triad, imu/data_raw at 1000 Hz: messages received / published',
                   'python -m mems_gyro_bench.imu_counter --expect',
                   'triad / one gyro, both without noise',
                   'one gyro: what the noise adds to a sample [ns]',
                   "slowest / fastest: how far the machine's speed moved",
                   'python -m mems_gyro_bench --quick --full --quiet --out BENCHMARKS.md'):
        assert needle in text, needle
    # the table printed on stdout has the target column
    assert 'target' in res.stdout and '>= 0.85' in res.stdout
    # commands relative to the workspace, no path of this machine
    assert '--params-file config/r1_paper.yaml' in text
    for machine_path in (str(REPO), str(tmp_path), '/install/', os.path.expanduser('~') + '/'):
        assert machine_path not in text, machine_path

    # --render rebuilds the same report from the saved results, measuring nothing
    again = tmp_path / 'again.md'
    res = _bench('--render', tmp_path / 'logs' / 'results.json', '--out', again, timeout=120)
    assert res.returncode == 0, res.stderr
    rendered = again.read_text()
    assert '(`bench --render`, nothing re-measured)' in rendered
    strip = (lambda t: [ln for ln in t.splitlines() if not ln.startswith('Written by')])
    assert strip(rendered) == strip(text)
    saved = json.loads((tmp_path / 'logs' / 'results.json').read_text())
    assert saved['params'] == 'config/r1_paper.yaml' and saved['rounds']
    # the machine's speed probed before every case of a round, and once after the last
    probed = [k for k in saved['rounds'][0] if k.startswith('machine_ms_before_')]
    assert probed[0] == 'machine_ms_before_kernel' and probed[-1] == 'machine_ms_before_end'
    assert {'machine_ms_before_graph', 'machine_ms_before_record'} <= set(probed)


def test_render_relativises_an_old_runs_install_path(tmp_path):
    absolute = '/somewhere/install/mems_gyro_nodes/share/mems_gyro_nodes/config/r1_paper.yaml'
    results = {'sizes': dict(config.QUICK.__dict__), 'cases': ['graph'], 'params': absolute,
               'argv': [], 'ncpu': 2, 'rounds': [{'graph': 1000.0}], 'extra': {},
               'machine': {'nproc': 2, 'affinity': [0, 1], 'cpu_model': 'x', 'kernel': 'k',
                           'python': '3'},
               'commands': {'graph': [f'scripts/ros2run mems_gyro_nodes plant --ros-args '
                                      f'--params-file {absolute}']}}
    path = tmp_path / 'results.json'
    path.write_text(json.dumps(results))
    res = _bench('--render', path, '--out', tmp_path / 'r.md', timeout=120)
    assert res.returncode == 0, res.stderr
    text = (tmp_path / 'r.md').read_text()
    assert '--params-file config/r1_paper.yaml' in text and '/somewhere' not in text


def test_display_path_names_no_machine_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / 'config').mkdir()
    assert config.display_path(str(tmp_path / 'config' / 'a.yaml')) == 'config/a.yaml'
    assert config.display_path('config/a.yaml') == 'config/a.yaml'
    assert config.display_path('/x/install/mems_gyro_nodes/share/mems_gyro_nodes/config/'
                               'b.yaml') == 'config/b.yaml'
    assert config.display_path('/elsewhere/c.yaml') == 'c.yaml'


def test_plant_log_lines_are_parsed():
    text = ('[INFO] [1797224752.100000000] [g0.plant]: started: 36422 samples (0.03 s simulated) '
            'at 1214091.9 Hz\n'
            '[INFO] [1797224753.000000000] [g0.force_balance]: done: 36422 samples in 0.9 s wall '
            '(1 samples/s)\n'
            '[INFO] [1797224754.100000000] [g0.plant]: done: 36422 samples in 2.00 s wall '
            '(18,211 samples/s)\n')
    (run,) = graph_case.plant_runs(text)
    assert run.node == 'g0.plant' and run.samples == 36422
    assert run.wall == pytest.approx(2.0) and run.rate == pytest.approx(18211.0)
    g = graph_case.GraphResult(
        [run, graph_case.PlantRun('g1.plant', 1000, 1797224752.6, 1797224756.1, 3.5)])
    assert g.rate == pytest.approx(37422 / 4.0)


def test_sandbox_domains_stay_in_the_bench_range():
    with config.sandbox() as box:
        assert box.domain_id in config.BENCH_DOMAINS
        env = box.env(MEMS_GYRO_CPUS='0')
        assert env['ROS_DOMAIN_ID'] == str(box.domain_id)
        assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
        assert env['MEMS_GYRO_CPUS'] == '0'


@pytest.mark.timeout(900)
def test_bench_quick_baseline_runs_the_old_code_beside_this(tmp_path):
    """``--baseline HEAD``: exported, built in its own tree, its graph and engines side by side."""
    out = tmp_path / 'BENCHMARKS.md'
    before = shm_snapshot()
    try:
        res = _bench('--quick', '--quiet', '--cases', 'baseline', '--baseline', 'HEAD',
                     '--baseline-dir', tmp_path / 'bl', '--out', out, '--logs', tmp_path / 'logs',
                     timeout=880)
    finally:
        cleanup_shm(before)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-5000:]
    saved = json.loads((tmp_path / 'logs' / 'results.json').read_text())
    b = saved['extra']['baseline']
    sha = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=REPO, capture_output=True,
                         text=True).stdout.strip()
    assert b['label'] == sha[:7] and b['rev'] == 'HEAD'
    root = tmp_path / 'bl' / sha[:12]
    assert (root / 'install' / 'local_setup.bash').is_file() and (root / 'tree' / 'src').is_dir()
    # the baseline's workers imported the baseline's build, this tree's workers this workspace's
    (old_core,), (this_core,) = b['cores']['old'], b['cores']['this']
    assert old_core.startswith(str(root / 'install'))
    assert not this_core.startswith(str(tmp_path))
    (v,) = saved['rounds']
    # each tree's workers each took a call: the spread is theirs, fastest over slowest
    for tree in ('this', 'old'):
        assert v[f'baseline_fast_workers_{tree}'] >= 1.0
    for part in ('graph', 'fast', 'plain'):
        assert v[f'baseline_{part}_this'] > 0 and v[f'baseline_{part}_old'] > 0
    text = out.read_text()
    for needle in (f'| 8 before/after | graph: this / {sha[:7]} |',
                   f'| 8 before/after | kernel: this / {sha[:7]} |',
                   f'| 8 before/after | plain engine: this / {sha[:7]} |',
                   '>= 0.95', '>= 0.85', '--baseline HEAD'):
        assert needle in text, needle
    assert str(tmp_path) not in text and str(REPO) not in text
