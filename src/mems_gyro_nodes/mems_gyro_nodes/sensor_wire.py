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
CDR bytes of the live sensor's messages: sensor_msgs/Imu out, the motion inputs in.

Like :mod:`mems_gyro_nodes.wire`, no message objects: gyro_sensor packs a
whole chunk of ``imu/data_raw`` messages with one numpy structured array
(the fixed header, frame, padding and the 37 float64 of an Imu), and reads
the angular velocity of an input message straight from its bytes.  Tests
compare both with rclpy's own serializer.

XCDR1 layout (offsets from the payload, after the 4-byte encapsulation):
``std_msgs/Header`` (int32 sec, uint32 nanosec, string frame_id as uint32
length with the NUL, then bytes), padding to 8, then the float64 fields.
sensor_msgs/Imu: orientation x y z w, orientation_covariance[9],
angular_velocity x y z, angular_velocity_covariance[9],
linear_acceleration x y z, linear_acceleration_covariance[9].
"""

from __future__ import annotations

import struct
from typing import List, Sequence, Tuple

import numpy as np

_LE = b'\x00\x01\x00\x00'
IMU_DOUBLES = 37
# float64 indices in an Imu after its header
I_ORIENT, I_ORIENT_COV, I_ANG, I_ANG_COV, I_LIN, I_LIN_COV = 0, 4, 13, 16, 25, 28


def imu_covariance(variances: Sequence[float]) -> List[float]:
    """Return a row-major 3x3 diagonal covariance from the x, y, z variances."""
    vx, vy, vz = (float(v) for v in variances)
    return [vx, 0.0, 0.0, 0.0, vy, 0.0, 0.0, 0.0, vz]


class ImuCodec:
    """
    imu/data_raw of a gyro: orientation and linear acceleration marked unreported (-1).

    ``variances``: the angular_velocity_covariance diagonal (x, y, z).  The
    orientation is the identity quaternion (the message's default) and the
    linear acceleration zero, each with element 0 of its covariance at -1
    (REP-145: "if a data field is unreported").
    """

    def __init__(self, frame_id: str, variances: Sequence[float]):
        raw = frame_id.encode('utf-8') + b'\x00'
        head = 12 + len(raw)
        pad = (-head) % 8
        self.size = 4 + head + pad + 8 * IMU_DOUBLES
        self._dtype = np.dtype({
            'names': ['enc', 'sec', 'nsec', 'slen', 'frame', 'data'],
            'formats': ['V4', '<i4', '<u4', '<u4', f'S{len(raw)}', ('<f8', IMU_DOUBLES)],
            'offsets': [0, 4, 8, 12, 16, 16 + len(raw) + pad],
            'itemsize': self.size})
        self._raw = raw
        row = np.zeros(IMU_DOUBLES)
        row[I_ORIENT + 3] = 1.0
        row[I_ORIENT_COV] = -1.0
        row[I_ANG_COV:I_ANG_COV + 9] = imu_covariance(variances)
        row[I_LIN_COV] = -1.0
        self.template = row

    def pack_many(self, stamps_ns: np.ndarray, angular: np.ndarray) -> List[bytes]:
        """One message per row: ``angular`` (n, 3) rad/s, ``stamps_ns`` (n,) int64."""
        n = len(stamps_ns)
        a = np.zeros(n, dtype=self._dtype)
        a['enc'] = np.frombuffer(_LE, dtype='V4')[0]
        sec, nsec = np.divmod(np.asarray(stamps_ns, dtype=np.int64), 1_000_000_000)
        a['sec'] = sec
        a['nsec'] = nsec
        a['slen'] = len(self._raw)
        a['frame'] = self._raw
        data = np.broadcast_to(self.template, (n, IMU_DOUBLES)).copy()
        data[:, I_ANG:I_ANG + 3] = angular
        a['data'] = data
        buf = a.tobytes()
        s = self.size
        return [buf[i * s:(i + 1) * s] for i in range(n)]

    @staticmethod
    def unpack(data: bytes) -> Tuple[int, str, Tuple[float, ...]]:
        """(stamp ns, frame_id, the 37 doubles) of any sensor_msgs/Imu."""
        stamp, frame, off, e = _header(data)
        return stamp, frame, struct.unpack_from(f'{e}{IMU_DOUBLES}d', data, _align8(off))


def _align8(off: int) -> int:
    return off + (-(off - 4)) % 8


def _header(data: bytes) -> Tuple[int, str, int, str]:
    """(stamp ns, frame_id, offset after the header, struct byte order) of a stamped message."""
    e = '>' if data[1] == 0 else '<'
    sec, nsec, n = struct.unpack_from(e + 'iII', data, 4)
    frame = bytes(data[16:16 + max(0, n - 1)]).decode('utf-8', errors='replace')
    return sec * 1_000_000_000 + nsec, frame, 16 + n, e


# where the angular velocity sits (float64 index after the 8-aligned header), per source
_ANGULAR_AT = {'vector3': 0, 'twist': 3, 'imu': I_ANG}
ODOMETRY_TWIST_ANGULAR = 7 + 36 + 3   # after child_frame_id: pose (7 + 36), twist.linear (3)


def decode_angular(kind: str, data: bytes) -> Tuple[int, str, Tuple[float, float, float]]:
    """
    (stamp ns, frame, (wx, wy, wz)) of a motion-input message of ``kind``.

    kind: vector3 (geometry_msgs/Vector3Stamped vector), twist
    (geometry_msgs/TwistStamped twist.angular), imu (sensor_msgs/Imu
    angular_velocity), odometry (nav_msgs/Odometry twist.twist.angular; the
    frame returned is child_frame_id, the frame of the twist by REP-105).
    Raises ValueError on bytes too short for the type.
    """
    try:
        return _decode(kind, data)
    except struct.error as exc:
        raise ValueError(f'not a {kind} message: {exc}') from None


def _decode(kind: str, data: bytes) -> Tuple[int, str, Tuple[float, float, float]]:
    stamp, frame, off, e = _header(data)
    if kind == 'odometry':
        off += (-(off - 4)) % 4
        (n,) = struct.unpack_from(e + 'I', data, off)
        frame = bytes(data[off + 4:off + 4 + max(0, n - 1)]).decode('utf-8', errors='replace')
        base = _align8(off + 4 + n)
        w = struct.unpack_from(e + '3d', data, base + 8 * ODOMETRY_TWIST_ANGULAR)
    elif kind in _ANGULAR_AT:
        w = struct.unpack_from(e + '3d', data, _align8(off) + 8 * _ANGULAR_AT[kind])
    else:
        raise ValueError(f'unknown motion input kind {kind!r}')
    return stamp, frame, w


class ImuOutput:
    """imu/data_raw of a loop node: a z gyro's adaptive estimate, as gyro_sensor publishes it."""

    def __init__(self, node, design, codec: ImuCodec, publisher):
        self._node = node
        self._stamp = design.imu_outputs.stamp_ns
        self._codec = codec
        self._pub = publisher

    def send(self, index: int, rate: float) -> None:
        """Publish output ``index`` (stamped at its exact instant) with angular_velocity.z."""
        data = self._codec.pack_many(np.array([self._stamp(index)], dtype=np.int64),
                                     np.array([[0.0, 0.0, rate]]))[0]
        self._node.send(self._pub, data)


def imu_output(node) -> ImuOutput:
    """
    Return an ImuOutput on ``node`` (a LoopNode): its publisher, frame, analytic covariance.

    The publisher is an output the node flushes at its end, but not one that
    holds the start for ``wait_for_observers``: a recorder of the loop's
    topics need not subscribe to imu/data_raw too (``register_output``
    alone: ``output_publisher`` also makes the observers wait for it).
    """
    from mems_gyro_core.imu_noise import angular_velocity_variances
    from sensor_msgs.msg import Imu
    from mems_gyro_core import topics
    from .messages import OUTPUT_QOS
    cfg = node.cfg
    codec = ImuCodec(cfg.imu.frame_id, angular_velocity_variances(
        [node.design], cfg.imu.unmeasured_axis_variance))
    pub = node.register_output(node.create_publisher(Imu, topics.IMU_DATA_RAW, OUTPUT_QOS))
    return ImuOutput(node, node.design, codec, pub)
