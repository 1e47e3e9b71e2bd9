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

"""Which Fast DDS set-up a node process gets, from the environment it was started with."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from mems_gyro_nodes import dds_profile
import pytest

NS = {'d': 'http://www.eprosima.com'}


def _chosen(**environ):
    env = dict(environ)
    path = dds_profile.use_node_profile(env)
    return path, env.get(dds_profile.RANGE_ENV), env


@pytest.mark.parametrize('given', [{}, {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'},
                                   {'MEMS_GYRO_DDS_TRANSPORT': 'udp'}])
def test_localhost_becomes_the_udp_loopback_profile(given):
    path, rng, env = _chosen(**given)
    assert path == dds_profile.LOCALHOST_PROFILE_FILE
    assert env[dds_profile.ENV] == path
    assert rng == 'SYSTEM_DEFAULT'    # the profile is the range: rmw_fastrtps adds nothing


@pytest.mark.parametrize('given', [{'MEMS_GYRO_DDS_TRANSPORT': 'shm'},
                                   {'MEMS_GYRO_DDS_TRANSPORT': 'shm',
                                    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}])
def test_shm_on_localhost_keeps_rmw_transports_with_the_lease(given):
    path, rng, env = _chosen(**given)
    assert path == dds_profile.PROFILE_FILE
    assert env[dds_profile.ENV] == path
    assert rng == 'LOCALHOST'


@pytest.mark.parametrize('given, kept', [
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}, 'SUBNET'),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'MEMS_GYRO_DDS_TRANSPORT': 'shm'}, 'SUBNET'),
    ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': 'robot'}, 'LOCALHOST'),
    ({'ROS_LOCALHOST_ONLY': '1'}, None),
])
def test_other_ranges_keep_rmw_transports_with_the_lease(given, kept):
    path, rng, _ = _chosen(**given)
    assert path == dds_profile.PROFILE_FILE
    assert rng == kept


def test_an_unknown_transport_is_refused_with_the_choices():
    said = "MEMS_GYRO_DDS_TRANSPORT='tcp': expected one of udp, shm"
    with pytest.raises(ValueError, match=said):
        _chosen(MEMS_GYRO_DDS_TRANSPORT='tcp')


def test_a_profile_of_the_users_is_left_alone():
    path, rng, env = _chosen(FASTDDS_DEFAULT_PROFILES_FILE='/their/profile.xml')
    assert path == '/their/profile.xml'
    assert rng is None and env == {'FASTDDS_DEFAULT_PROFILES_FILE': '/their/profile.xml'}


def test_the_loopback_profile_has_no_shared_memory_and_the_same_lease():
    def parsed(path):
        return ET.parse(path).getroot()
    lo, general = parsed(dds_profile.LOCALHOST_PROFILE_FILE), parsed(dds_profile.PROFILE_FILE)
    kinds = [t.text for t in lo.iterfind('.//d:transport_descriptor/d:type', NS)]
    assert kinds == ['UDPv4']
    assert lo.find('.//d:useBuiltinTransports', NS).text == 'false'
    assert [a.text for a in lo.iterfind('.//d:initialPeersList//d:address', NS)] == ['127.0.0.1']
    assert lo.find('.//d:metatrafficMulticastLocatorList', NS) is None
    for tag in ('leaseDuration', 'leaseAnnouncement', 'heartbeat_period'):
        mine, theirs = lo.find(f'.//d:{tag}', NS), general.find(f'.//d:{tag}', NS)
        assert ET.tostring(mine) == ET.tostring(theirs), tag
