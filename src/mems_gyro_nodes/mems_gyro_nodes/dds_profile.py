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
"""

from __future__ import annotations

import os

RANGE_ENV = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
PROFILE_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'fastdds_profile.xml')
ENV = 'FASTDDS_DEFAULT_PROFILES_FILE'


def use_node_profile(environ=os.environ) -> str:
    """
    Point Fast DDS at the nodes' profile, and discovery at localhost, unless the user chose.

    Returns the profile file in use.
    """
    if not environ.get(ENV):
        environ[ENV] = PROFILE_FILE
    if not environ.get(RANGE_ENV) and not environ.get('ROS_LOCALHOST_ONLY'):
        environ[RANGE_ENV] = 'LOCALHOST'
    return environ[ENV]
