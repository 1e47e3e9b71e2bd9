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
"""Bad input refused at start-up, through the real executables: exit 2 and a message naming it."""

from __future__ import annotations

import textwrap

import pytest

from graph_cases import R1

FILE = ['--ros-args', '--params-file', R1]


def _refused(graph, node: str, args, *said: str) -> str:
    r = graph.start_node(node, args=args).wait(60)
    assert r.returncode == 2, r.output
    for s in said:
        assert s in r.output, r.output
    return r.output


@pytest.mark.parametrize('override, said', [
    ('noise.seed:=1.5', 'noise.seed: expected an integer, got float 1.5'),
    ('duration_s:=1', 'duration_s: expected a double, got the integer 1'),
    ('addon.enabled:=1', 'addon.enabled: expected true or false, got 1'),
    ('frame_id:=[1.0]', 'frame_id: expected a string'),
    ('controller.num_z:=[1, 2]', 'controller.num_z: every element must be a finite double'),
])
def test_override_of_another_type_than_the_file_is_refused_with_the_key(graph, override, said):
    # rcl alone keeps the file's value and drops the override silently; the node compares
    _refused(graph, 'plant', FILE + ['-p', override], f'-p {override}: {said}')


def test_override_for_another_node_is_left_to_it(graph):
    out = _refused(graph, 'plant', FILE + ['-p', 'plant:noise.seed:=1.5'], 'noise.seed')
    assert 'expected an integer' in out
    # the same rule for the scenario does not concern the plant: it starts (and waits for its peers)
    p = graph.start_node('plant', args=FILE + ['-p', 'scenario:noise.seed:=1.5', '-p', 'startup_timeout_s:=1.0'])
    r = p.wait(60)
    assert r.returncode == 1 and 'did not start within startup_timeout_s' in r.output, r.output


@pytest.mark.parametrize('section, near', [
    ('/**/plnat', '/**/plant'), ('force_balanse', 'force_balance'), ('/gyro1/adaptive_adon', '/gyro1/adaptive_addon'),
])
def test_params_file_section_naming_no_node_is_refused_with_the_nearest(graph, tmp_path, section, near):
    typo = tmp_path / 'typo.yaml'
    typo.write_text(f'{section}:\n  ros__parameters:\n    noise:\n      seed: 3\n')
    _refused(graph, 'force_balance', FILE + ['--params-file', str(typo)],
             f"section '{section}' names no node of the graph", f"did you mean '{near}'")


def test_params_file_sections_that_name_nodes_are_accepted(graph, tmp_path):
    ok = tmp_path / 'ok.yaml'
    ok.write_text(textwrap.dedent('''
        /**/plant:
          ros__parameters: {noise: {seed: 3}}
        /gyro1/*:
          ros__parameters: {noise: {seed: 4}}
        /*/plant:
          ros__parameters: {noise: {seed: 5}}
    '''))
    p = graph.start_node('plant', args=FILE + ['--params-file', str(ok), '-p', 'startup_timeout_s:=1.0'])
    r = p.wait(60)
    assert r.returncode == 1 and 'did not start within' in r.output, r.output


def test_params_file_rcl_cannot_parse_is_refused_with_exit_2(graph, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('plan*:\n  ros__parameters: {noise: {seed: 5}}\n')
    _refused(graph, 'plant', FILE + ['--params-file', str(bad)], 'parameter error', "Couldn't parse params file")


CSV_CASES = {
    'missing': (None, 'cannot read'),
    'malformed': ('time_s,rate_rad_s\n0.0,0.1\n0.001,abc\n', 'row 3 is not "time_s,rate_rad_s"'),
    'three_fields': ('0.0,0.1\n0.001,0.2,9\n', 'row 2 is not "time_s,rate_rad_s"'),
    'non_finite': ('0.0,0.1\n# comment\n0.001,nan\n', 'row 3 has a non-finite value'),
    'infinite_time': ('0.0,0.1\ninf,0.2\n', 'row 2 has a non-finite value'),
    'decreasing': ('0.0,0.1\n0.002,0.2\n0.001,0.3\n', 'row 3: time 0.001 s is not after'),
    'repeated': ('0.0,0.1\n0.0,0.2\n', 'row 2: time 0.0 s is not after'),
    'no_rows': ('time_s,rate_rad_s\n# nothing\n', 'no rows'),
    'binary': (b'\xff\xfe\x00\x01', 'not a text CSV file'),
}


@pytest.mark.parametrize('case', list(CSV_CASES))
def test_bad_scenario_csv_stops_the_scenario_node_with_exit_2_and_the_row(graph, tmp_path, case):
    body, said = CSV_CASES[case]
    path = tmp_path / 'rates.csv'
    if isinstance(body, bytes):
        path.write_bytes(body)
    elif body is not None:
        path.write_text(body)
    args = FILE + ['-p', 'scenario.components:=[csv]', '-p', f'scenario.csv.path:={path}']
    _refused(graph, 'scenario', args, 'scenario.csv.path', said)


def test_unstable_compensator_is_refused_with_its_poles(graph):
    out = _refused(graph, 'force_balance', FILE + ['-p', 'controller.velocity_gain_n_s_per_m:=0.1'],
                   'force-balance loop is unstable', 'closed-loop poles', 'spectral radius 2.258')
    assert '-1.71071+1.47387j' in out


def test_theorem_1_violation_is_refused_with_psi(graph):
    _refused(graph, 'adaptive_addon', FILE + ['-p', 'addon.bpf_center_ratio:=1.5', '-p', 'addon.bpf_bandwidth_hz:=100.0'],
             'Theorem 1 condition fails: psi = -92.570 deg')


def test_unknown_dds_transport_is_refused_with_the_variable(graph):
    env = {**graph.env, 'MEMS_GYRO_DDS_TRANSPORT': 'tcp'}
    r = graph.start_node('plant', args=FILE, env=env).wait(60)
    assert r.returncode == 2, r.output
    assert "MEMS_GYRO_DDS_TRANSPORT='tcp': expected one of udp, shm" in r.output, r.output
