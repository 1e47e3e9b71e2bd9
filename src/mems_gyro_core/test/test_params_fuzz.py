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
Fuzz of the params loader: any YAML value in any key gives a ConfigError or the value written.

A params file is user input: whatever it holds, ``load_config`` either
refuses it with ConfigError (whose text names the key) or returns a
configuration that holds exactly what the file says; it never raises
anything else and never substitutes a value.
"""

from __future__ import annotations

import math

from hypothesis import given, HealthCheck, settings, strategies as st
from mems_gyro_core.params import (ConfigError, load_config, read_params_file, SCHEMA,
                                   SCHEMA_BY_NAME)
import pytest
import yaml

FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[
                HealthCheck.function_scoped_fixture])

scalars = st.one_of(st.none(), st.booleans(), st.integers(-2 ** 70, 2 ** 70),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=20))
yaml_values = st.recursive(
    scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                     st.dictionaries(st.text(max_size=8), inner, max_size=3)),
    max_leaves=8)
keys = st.one_of(st.sampled_from([s.name for s in SCHEMA]), st.text(max_size=20))


def _nest(flat):
    tree = {}
    for name, value in flat.items():
        node = tree
        parts = name.split('.')
        for p in parts[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                return None
            node = nxt
        if parts[-1] in node and isinstance(node[parts[-1]], dict):
            return None
        node[parts[-1]] = value
    return tree


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b and type(a) is type(b)


@FUZZ
@given(st.dictionaries(keys, yaml_values, max_size=4))
def test_any_value_in_any_key_is_refused_or_taken_as_written(tmp_path, flat):
    tree = _nest(flat)
    if tree is None:
        return                       # one key a prefix of another: not expressible as YAML
    path = tmp_path / 'fuzz.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': tree}}))
    try:
        cfg = load_config(str(path))
    except ConfigError as exc:
        assert str(exc)
        return
    for name, value in flat.items():
        if name in SCHEMA_BY_NAME:
            got = cfg.flat[name]
            assert _same(list(got) if isinstance(got, tuple) else got, value), (name, value, got)


@FUZZ
@given(st.binary(max_size=200))
def test_any_bytes_as_a_params_file_are_refused_or_read(tmp_path, raw):
    path = tmp_path / 'raw.yaml'
    path.write_bytes(raw)
    try:
        flat = read_params_file(str(path))
    except ConfigError as exc:
        assert str(exc)                       # refused, saying why
    else:
        assert isinstance(flat, dict) and all(isinstance(k, str) for k in flat)


@FUZZ
@given(yaml_values, st.text(max_size=12))
def test_any_document_shape_is_refused_or_read(tmp_path, doc, section):
    path = tmp_path / 'shape.yaml'
    path.write_text(yaml.safe_dump({section or '/**': doc}))
    try:
        cfg = load_config(str(path))
    except ConfigError as exc:
        assert str(exc)                       # refused, saying why
    else:
        assert set(cfg.flat) <= set(SCHEMA_BY_NAME)     # read: only parameters it knows


def test_known_value_of_the_wrong_type_names_the_key(tmp_path):
    path = tmp_path / 'typed.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'noise': {'seed': 1.5}}}}))
    with pytest.raises(ConfigError, match='noise.seed: expected an integer'):
        load_config(str(path))
