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
ROS 2 params files, read and written as ``--params-file`` treats them.

A params file is nested YAML in node sections with wildcards; the rest of
the package sees flat dotted names.  Reading resolves the sections the way
rcl does for one node, refuses a section that names no node of the graph
(rcl would silently ignore it), and flattens; :func:`load_config` then
validates through the same :func:`~mems_gyro_core.gyro_config.config_from_flat`
the nodes use.  Writing (:func:`to_params_yaml`) gives back a file that
restarts the same run.
"""

from __future__ import annotations

import difflib
import fnmatch
import os
import re
from typing import Any, Dict, Mapping, Optional

import yaml

from .gyro_config import config_from_flat, GyroConfig
from .param_schema import SCHEMA_BY_NAME
from .param_spec import ConfigError


def _flatten(prefix: str, tree: Mapping[str, Any], out: Dict[str, Any], where: str) -> None:
    """
    Dotted names of the leaves; a mapping where a parameter is, or an empty one, stays a leaf.

    So ``mass_kg: {}`` is refused by the type check instead of vanishing
    (and the default silently taking its place).
    """
    for key, value in tree.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, Mapping) and value and name not in SCHEMA_BY_NAME:
            _flatten(name, value, out, where)
        else:
            out[name] = value


def _section_matches(section: str, node_name: Optional[str]) -> bool:
    """ROS 2 params-file node keys: fully qualified names with ``/**`` and ``*`` wildcards."""
    if section in ('/**', '**'):
        return True
    if node_name is None:
        return False
    pat = '/' + section.lstrip('/')
    fqn = '/' + node_name.lstrip('/')
    rx = ''
    i = 0
    while i < len(pat):
        if pat.startswith('/**', i):
            rx += '(/[^/]+)*'
            i += 3
        elif pat[i] == '*':
            rx += '[^/]*'
            i += 1
        else:
            rx += re.escape(pat[i])
            i += 1
    return re.fullmatch(rx, fqn) is not None


#: the node names of the graph (and of the live sensor): a params-file section must name one
#: of them
GRAPH_NODE_NAMES = ('scenario', 'plant', 'force_balance', 'adaptive_addon', 'drive', 'tuner',
                    'gyro_sensor')


def check_section_names(path: str, sections) -> None:
    """
    Refuse a section that can apply to no node of the graph (a misspelt ``/**/plnat:``).

    rcl silently ignores a section no node matches, so the run would go on
    without the values the user wrote; the nearest node name is suggested.
    """
    for section in sections:
        text = str(section)
        last = text.rstrip('/').rsplit('/', 1)[-1]
        if not last or any(fnmatch.fnmatchcase(n, last) for n in GRAPH_NODE_NAMES):
            continue
        near = difflib.get_close_matches(last, GRAPH_NODE_NAMES, n=1, cutoff=0.0)
        raise ConfigError(f'params file {path!r}: section {text!r} names no node of the graph '
                          f'(did you mean {text[:len(text) - len(last)] + near[0]!r}? nodes: '
                          + ', '.join(GRAPH_NODE_NAMES) + '; "/**" applies to every node)')


def read_params_file(path: str, node_name: Optional[str] = None) -> Dict[str, Any]:
    """
    Flat ``{dotted.name: value}`` from a ROS 2 params file.

    Sections ``/**`` apply to every node; a section named after ``node_name``
    (with or without namespace) overrides them, as ``--params-file`` does.
    A section that names no node of the graph is refused.
    """
    try:
        with open(path, 'r', encoding='utf-8') as f:
            doc = yaml.safe_load(f)
    except OSError as exc:
        raise ConfigError(f'cannot read params file {path!r}: {exc.strerror}') from exc
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ConfigError(f'params file {path!r} is not valid YAML: {exc}') from exc
    if not isinstance(doc, Mapping):
        raise ConfigError(
            f'params file {path!r}: expected a mapping of node sections, e.g. "/**:"')
    check_section_names(path, doc.keys())
    flat: Dict[str, Any] = {}
    ordered = sorted(doc.items(), key=lambda kv: 0 if str(kv[0]) in ('/**', '**') else 1)
    for section, body in ordered:
        if not _section_matches(str(section), node_name):
            continue
        if not isinstance(body, Mapping) or 'ros__parameters' not in body:
            raise ConfigError(
                f'params file {path!r}: section {section!r} needs a "ros__parameters:" mapping')
        params = body['ros__parameters']
        if not isinstance(params, Mapping):
            raise ConfigError(f'params file {path!r}: {section}.ros__parameters must be a mapping')
        _flatten('', params, flat, path)
    return flat


def load_config(path: str, node_name: Optional[str] = None,
                overrides: Optional[Mapping[str, Any]] = None) -> GyroConfig:
    """Read a params file (its ``/**`` and ``node_name`` sections), apply overrides, validate."""
    flat = read_params_file(path, node_name)
    if overrides:
        flat.update(overrides)
    return config_from_flat(flat, source=os.path.abspath(path))


def to_params_yaml(flat: Mapping[str, Any], section: str = '/**') -> str:
    """Render a flat mapping as a ROS 2 params file (nested, doubles as doubles)."""
    tree: Dict[str, Any] = {}
    for name, value in flat.items():
        node = tree
        parts = name.split('.')
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = list(value) if isinstance(value, tuple) else value
    return yaml.safe_dump({section: {'ros__parameters': tree}}, sort_keys=False)
