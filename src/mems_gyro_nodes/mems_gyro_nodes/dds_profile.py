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
The Fast DDS settings every node process runs with: a lease that load cannot break, fast repair.

Fast DDS keeps a remote participant for its lease duration (20 s by
default) after it last heard from it. A short lease would make a killed
peer known soon, but it also runs out for a live process that a loaded
machine starves of CPU for as long: with a lease of 1 s, force_balance
dropped a live adaptive_addon here mid-run (load average 28), and the
samples in flight to it were lost. The nodes announce a 5 s lease (an
announcement every 0.5 s: ten chances per lease; every participant
announces to every other, so this traffic grows as the square of the
processes, 16 for K = 4 gyros): a peer on another host that dies is dropped
within about 5 s; on one host, death is seen within 0.1 s through the
liveness locks of :mod:`mems_gyro_nodes.liveness`, which no load delays. A
reliable writer repairs what a reader missed on its heartbeat; 100 ms
instead of the default 3 s keeps a repair short. The profile is the default
one of the process, so it takes effect only where the user gave none
(``FASTDDS_DEFAULT_PROFILES_FILE``); ROS QoS from the code still applies.

Discovery stays on this host unless the user opens it: a node started
without ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (nor the older
``ROS_LOCALHOST_ONLY``) runs with ``LOCALHOST``, so a simulation never
joins, or disturbs, a robot's graph on the network by accident;
``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (and ``ROS_STATIC_PEERS`` for
hosts beyond the subnet) opens it.

On ``LOCALHOST`` the nodes talk over UDP loopback only, without Fast
DDS's shared-memory transport: rmw_fastrtps adds that transport to every
``LOCALHOST`` participant whatever the profile says, so the node sets the
range to ``SYSTEM_DEFAULT`` and loads ``fastdds_localhost_profile.xml``,
rmw_fastrtps's ``LOCALHOST`` set-up (no multicast, initial peers 127.0.0.1
over 32 participant ports) less the shared memory. With shared memory, a
survivor of a killed peer crashed in its own teardown: rclpy's
``destroy_node`` ended in a segmentation fault (exit -11 instead of 1) in 2
of 2 full suites (RELIABILITY.md row 80), and the killed process's segments
stay in /dev/shm. Over UDP neither happened in 5 full suites.
``MEMS_GYRO_DDS_TRANSPORT=shm`` keeps rmw_fastrtps's transports. Neither is
the faster one beyond the machine's spread: ``python -m mems_gyro_bench
--cases graph,record --repeats 3``, once with each, gave the four-process
graph 7.27-7.35 k samples/s over UDP against 6.56-7.26 k with shared
memory, and the graph recording every topic 4.41-4.43 k against 4.03-4.88 k.
"""

from __future__ import annotations

import os

RANGE_ENV = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
_HERE = os.path.dirname(os.path.abspath(__file__))
PROFILE_FILE = os.path.join(_HERE, 'fastdds_profile.xml')
#: the LOCALHOST range as rmw_fastrtps sets it up, over UDP loopback only (no shared memory)
LOCALHOST_PROFILE_FILE = os.path.join(_HERE, 'fastdds_localhost_profile.xml')
ENV = 'FASTDDS_DEFAULT_PROFILES_FILE'
#: the nodes' transport on LOCALHOST: UDP only (the default), or rmw_fastrtps's (shared memory)
TRANSPORT_ENV = 'MEMS_GYRO_DDS_TRANSPORT'
TRANSPORTS = ('udp', 'shm')


def use_node_profile(environ=os.environ) -> str:
    """
    Point Fast DDS at the nodes' profile, and discovery at localhost, unless the user chose.

    A profile file of the user's (``FASTDDS_DEFAULT_PROFILES_FILE``) is
    left alone with the range as given. Otherwise ``LOCALHOST`` (given, or
    the default when neither ``ROS_AUTOMATIC_DISCOVERY_RANGE`` nor
    ``ROS_LOCALHOST_ONLY`` is set) becomes the UDP-only localhost profile on
    ``SYSTEM_DEFAULT``, unless ``MEMS_GYRO_DDS_TRANSPORT=shm`` or
    ``ROS_STATIC_PEERS`` names hosts to reach (rmw_fastrtps adds them only
    to ``LOCALHOST`` and ``SUBNET``); those and any other range keep
    rmw_fastrtps's transports with the lease and heartbeat of
    ``fastdds_profile.xml``. Returns the profile file in use; ValueError
    for a transport it does not know.
    """
    transport = environ.get(TRANSPORT_ENV, '') or 'udp'
    if transport not in TRANSPORTS:
        raise ValueError(f'{TRANSPORT_ENV}={transport!r}: expected one of '
                         f'{", ".join(TRANSPORTS)} (udp: UDP loopback only, the default)')
    if environ.get(ENV):
        return environ[ENV]
    legacy = bool(environ.get('ROS_LOCALHOST_ONLY'))
    if not environ.get(RANGE_ENV) and not legacy:
        environ[RANGE_ENV] = 'LOCALHOST'
    peers = environ.get('ROS_STATIC_PEERS')
    if (transport == 'udp' and environ.get(RANGE_ENV) == 'LOCALHOST' and not legacy
            and not peers):
        environ[RANGE_ENV] = 'SYSTEM_DEFAULT'
        environ[ENV] = LOCALHOST_PROFILE_FILE
    else:
        environ[ENV] = PROFILE_FILE
    return environ[ENV]
