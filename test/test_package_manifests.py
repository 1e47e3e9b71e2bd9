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
"""Each package.xml declares what its package imports, and nothing it does not use.

colcon and rosdep know a package's dependencies only from its package.xml;
an import it does not declare works here (the venv has everything) and
breaks on a machine that installs by the manifest. The map below turns an
import into its rosdep key; the few libraries with no rosdep key (PyPI
only) must be pinned in requirements.txt instead, and the few declared
dependencies that no import shows say why.
"""

from __future__ import annotations

import ast
from pathlib import Path
import re
import sys
from typing import Dict, Set
import xml.etree.ElementTree as ET

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.name for p in (REPO / 'src').iterdir() if (p / 'package.xml').is_file())
#: Python libraries and their rosdep keys
PY_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
           'matplotlib': 'python3-matplotlib', 'tqdm': 'python3-tqdm',
           'numba': 'python3-numba', 'llvmlite': 'python3-numba', 'pytest': 'python3-pytest'}
#: libraries without a rosdep key: their PyPI distribution in requirements.txt
PIP_ONLY = {'allantools': 'AllanTools', 'mcap': 'mcap', 'rosbags': 'rosbags'}
#: declared, and used other than by an import of the package's modules
USED_OTHERWISE = {
    'mems_gyro_bench': {'mems_gyro_tools': 'the record case runs its `record` executable',
                        'python3-scipy': 'imported by the profiled gyro_composed it starts'},
    'mems_gyro_nodes': {'std_msgs': 'the Header the CDR codecs of wire.py write and read'},
}


def imports_of(package: str) -> Set[str]:
    """Top-level names the package's modules import (tests excluded), less the stdlib."""
    names: Set[str] = set()
    for path in (REPO / 'src' / package / package).rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names.update(a.name.split('.')[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return {n for n in names if n not in sys.stdlib_module_names and n != package}


def declared(package: str) -> Dict[str, Set[str]]:
    """The package.xml's dependencies by kind: run (depend, exec_depend) and test."""
    root = ET.parse(REPO / 'src' / package / 'package.xml').getroot()
    run = {e.text.strip() for tag in ('depend', 'exec_depend') for e in root.iter(tag)}
    test = {e.text.strip() for e in root.iter('test_depend')}
    return {'run': run, 'test': test}


def key_of(name: str) -> str:
    return PY_KEYS.get(name, name)


@pytest.mark.parametrize('package', PACKAGES)
def test_every_import_is_declared(package):
    deps = declared(package)
    known = deps['run'] | deps['test']
    pinned = REPO.joinpath('requirements.txt').read_text()
    missing = []
    for name in sorted(imports_of(package)):
        if name in PIP_ONLY:
            if not re.search(rf'^{re.escape(PIP_ONLY[name])}==', pinned, re.M):
                missing.append(f'{name} (no rosdep key: pin {PIP_ONLY[name]} in requirements.txt)')
        elif key_of(name) not in known:
            missing.append(f'{name} (declare <exec_depend>{key_of(name)}</exec_depend>)')
    assert not missing, f'{package}/package.xml misses: {missing}'


@pytest.mark.parametrize('package', PACKAGES)
def test_every_run_dependency_is_used(package):
    used = {key_of(n) for n in imports_of(package)}
    allowed = USED_OTHERWISE.get(package, {})
    unused = sorted(d for d in declared(package)['run'] if d not in used and d not in allowed)
    assert not unused, f'{package}/package.xml declares what it never imports: {unused}'


def test_the_detector_reads_imports():
    assert {'numpy', 'rclpy', 'mems_gyro_core'} <= imports_of('mems_gyro_nodes')
    assert 'os' not in imports_of('mems_gyro_nodes')
    assert 'mems_gyro_core' not in imports_of('mems_gyro_core')
