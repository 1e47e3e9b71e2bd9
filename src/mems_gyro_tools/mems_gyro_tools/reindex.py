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
``reindex``: make the bag a killed recorder left whole again, as ``ros2 bag reindex``.

Usage::

    reindex BAG_DIR        (or python -m mems_gyro_tools.reindex BAG_DIR)

Every ``*.mcap`` file of the bag directory is read. A file with its
summary and footer is complete and kept as it is (its statistics read
from the summary). A file without them (the one being written when the
recorder was killed) is read record by record with the ``mcap`` stream
reader, which needs no summary, up to the first record that is torn or
fails its CRC; every complete record before it (schemas, channels, the
messages of every complete chunk) is written into a new file closed
whole, which replaces the torn one once it opens with rosbags and holds
what was read. Then ``metadata.yaml`` is rewritten listing every file.
What a torn file held after its last complete chunk is lost (with the
recorder's flush period of 1 s: at most the last second of messages).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
from pathlib import Path
import re
import struct
import sys
from typing import Dict, List, Tuple

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Footer, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.rosbag2.metadata import parse_qos

from .bag_writer import BagFile, BagTopic, McapFile, write_metadata


@dataclasses.dataclass
class FileReport:
    """What ``reindex`` found in one storage file."""

    name: str
    status: str              # 'complete' | 'recovered' | 'empty'
    messages: int


def _split_index(path: Path) -> Tuple[int, str]:
    m = re.search(r'_(\d+)$', path.stem)
    return (int(m.group(1)) if m else -1, path.name)


def _topic_key(channel: Channel, schema) -> Tuple[str, str, str, str]:
    meta = channel.metadata or {}
    return (channel.topic, schema.name if schema else '', meta.get('offered_qos_profiles', ''),
            meta.get('topic_type_hash', ''))


class _Topics:
    """The topics of the whole bag, one per (name, type, QoS, hash) across its files."""

    def __init__(self):
        self.by_key: Dict[tuple, BagTopic] = {}

    def topic(self, channel: Channel, schema) -> BagTopic:
        key = _topic_key(channel, schema)
        t = self.by_key.get(key)
        if t is None:
            msgdef = schema.data.decode() if schema else ''
            t = self.by_key[key] = BagTopic(len(self.by_key) + 1, key[0], key[1], msgdef,
                                            key[3], parse_qos(key[2]))
        return t


def _read_complete(path: Path, topics: _Topics) -> BagFile | None:
    """Count a file that has its summary; None when it has none (or it does not parse)."""
    try:
        with open(path, 'rb') as f:
            summary = make_reader(f).get_summary()
    except (McapError, struct.error, ValueError, EOFError):
        return None
    if summary is None or summary.statistics is None:
        return None
    st = summary.statistics
    out = BagFile(path.name)
    for cid, n in st.channel_message_counts.items():
        ch = summary.channels[cid]
        out.counts[topics.topic(ch, summary.schemas.get(ch.schema_id)).cid] = n
    if st.message_count:
        out.start_ns, out.end_ns = st.message_start_time, st.message_end_time
    return out


def _recover(path: Path, topics: _Topics) -> BagFile:
    """Rewrite the complete records of a torn file into a file closed whole; its counts."""
    tmp = path.with_name(path.name + '.reindex')
    if tmp.exists():
        tmp.unlink()
    out = McapFile(tmp)
    schemas: Dict[int, Schema] = {}
    written: Dict[int, BagTopic] = {}        # the torn file's channel id -> topic
    registered: List[BagTopic] = []
    local_id: Dict[int, int] = {}            # topic id -> channel id in the new file
    stats = BagFile(path.name)
    with open(path, 'rb') as f:
        reader = StreamReader(f, validate_crcs=True)
        # the torn record ends the reading: everything before it is kept
        with contextlib.suppress(McapError, struct.error, ValueError, EOFError):
            for rec in reader.records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    t = topics.topic(rec, schemas.get(rec.schema_id))
                    written[rec.id] = t
                    if t.cid not in local_id:
                        registered.append(t)
                        local_id[t.cid] = len(registered)
                        out.add(dataclasses.replace(t, cid=local_id[t.cid]))
                elif isinstance(rec, Message) and rec.channel_id in written:
                    t = written[rec.channel_id]
                    out.mcap.add_message(local_id[t.cid], rec.log_time, rec.data,
                                         rec.publish_time, rec.sequence)
                    stats.add(t.cid, rec.log_time, len(rec.data))
                elif isinstance(rec, Footer):
                    break
    out.finish()
    check = _read_complete(tmp, _Topics())
    if check is None or check.message_count != stats.message_count:
        raise McapError(f'{path}: the rewritten file does not hold the {stats.message_count} '
                        'messages read; the torn file is left as it was')
    os.replace(tmp, path)
    return stats


def reindex(bag_dir: os.PathLike) -> List[FileReport]:
    """Recover the torn files of ``bag_dir`` and rewrite its metadata.yaml; one report a file."""
    bag = Path(bag_dir)
    if not bag.is_dir():
        raise FileNotFoundError(f'{bag}: not a bag directory')
    paths = sorted(bag.glob('*.mcap'), key=_split_index)
    if not paths:
        raise FileNotFoundError(f'{bag}: no .mcap file to reindex')
    topics = _Topics()
    files: List[BagFile] = []
    reports: List[FileReport] = []
    for p in paths:
        stats = _read_complete(p, topics)
        if stats is not None:
            reports.append(FileReport(p.name, 'complete', stats.message_count))
        else:
            stats = _recover(p, topics)
            reports.append(FileReport(p.name, 'recovered' if stats.message_count else 'empty',
                                      stats.message_count))
        files.append(stats)
    write_metadata(bag, list(topics.by_key.values()), files)
    return reports


def main(argv: List[str] | None = None) -> int:
    """Reindex the bag directories given on the command line."""
    p = argparse.ArgumentParser(
        prog='reindex',
        description='Rebuild metadata.yaml of a rosbag2 MCAP bag and close the files a killed '
                    'recorder left open (their complete chunks kept), as ros2 bag reindex.')
    p.add_argument('bags', nargs='+', metavar='BAG_DIR')
    args = p.parse_args(argv)
    for bag in args.bags:
        try:
            reports = reindex(bag)
        except (OSError, McapError) as exc:
            print(f'reindex: {exc}', file=sys.stderr)
            return 2
        for r in reports:
            print(f'{bag}/{r.name}: {r.status}, {r.messages} messages')
        print(f'{bag}: metadata.yaml written, {sum(r.messages for r in reports)} messages '
              f'in {len(reports)} file(s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
