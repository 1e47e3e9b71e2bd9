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
"""make build drops numba's cached kernels when a core module they inline changes.

numba would otherwise load a kernel compiled from the old loop_math or
normals (it checks only the kernel's own file), and every bit-equality test
would run code the sources no longer hold.
"""

from __future__ import annotations

from importlib.machinery import SourceFileLoader
from importlib.util import module_from_spec, spec_from_loader
from pathlib import Path
import subprocess
import sys

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / 'scripts' / 'drop_stale_kernels'
_LOADER = SourceFileLoader('drop_stale_kernels', str(SCRIPT))
drop = module_from_spec(spec_from_loader('drop_stale_kernels', _LOADER))
_LOADER.exec_module(drop)


def _tree(tmp_path: Path):
    src = tmp_path / 'src' / 'core'
    src.mkdir(parents=True)
    (src / 'kernel.py').write_text('def advance(): pass\n')
    (src / 'normals.py').write_text('SIGN = 1\n')
    cache = tmp_path / 'install' / 'core' / '__pycache__'
    cache.mkdir(parents=True)
    files = [cache / 'kernel.advance-1.py311.nbi', cache / 'kernel.advance-1.py311.1.nbc']
    for f in files:
        f.write_bytes(b'old machine code')
    (cache / 'kernel.cpython-311.pyc').write_bytes(b'bytecode')
    return src, tmp_path / 'install', tmp_path / 'build' / 'stamp', files


def test_a_change_to_an_inlined_module_drops_the_cached_kernels(tmp_path):
    src, install, stamp, files = _tree(tmp_path)
    assert drop.drop_stale(src, install, stamp) == 2      # no stamp yet: a first build
    for f in files:
        f.write_bytes(b'compiled from the current sources')
    assert drop.drop_stale(src, install, stamp) == 0      # nothing changed: kept
    assert all(f.exists() for f in files)
    (src / 'normals.py').write_text('SIGN = -1\n')        # the kernel's own file is unchanged
    assert drop.drop_stale(src, install, stamp) == 2
    assert not any(f.exists() for f in files)
    assert (install / 'core' / '__pycache__' / 'kernel.cpython-311.pyc').exists()


def test_a_new_module_changes_the_hash(tmp_path):
    src, _, _, _ = _tree(tmp_path)
    before = drop.sources_hash(src)
    (src / 'extra.py').write_text('')
    assert drop.sources_hash(src) != before


def test_the_build_keeps_the_stamp_of_the_sources_it_installed():
    import mems_gyro_core    # the installed copy (the sources may have moved on since)
    stamp = REPO / 'build' / '.core-sources.sha256'
    assert stamp.is_file(), 'make build did not run scripts/drop_stale_kernels'
    assert stamp.read_text().strip() == drop.sources_hash(Path(mems_gyro_core.__file__).parent)


def test_a_missing_sources_directory_is_an_error(tmp_path):
    out = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / 'none'),
                          str(tmp_path), str(tmp_path / 'stamp')],
                         capture_output=True, text=True)
    assert out.returncode == 2
    assert 'no sources directory' in out.stderr
