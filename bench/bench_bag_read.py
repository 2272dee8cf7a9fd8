# Copyright 2026 tp_promp_ros maintainers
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
Time and peak memory of reading one large bag (issue 19).

    .venv/bin/python bench/bench_bag_read.py [--messages 1000000] [--storage mcap] [--keep DIR]

Writes a bag of ``messages`` gripper PoseStamped messages at 1 kHz (a slow
sine, so the motion starts at once) plus two object topics at 10 Hz from 0.5 s
before, then reads it with ``msg_adapters.bags.read_raw_bag`` in a fresh
process and prints the bag size, the read time and that process' peak RSS
(ru_maxrss).  The messages are serialized once and patched, so writing 1e6
takes seconds.
"""

import argparse
from pathlib import Path
import struct
import subprocess
import sys
import tempfile

import numpy as np

CHILD = r"""
import resource, sys, time
from msg_adapters.bags import read_raw_bag
t = time.perf_counter()
raw = read_raw_bag(sys.argv[1], '/gripper/pose',
                   {'object_a': '/object_a/pose', 'object_b': '/object_b/pose'})
print(time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
      len(raw.trajectory.times))
"""


def write_large_bag(path, n, storage='mcap'):
    """Write the bag: n gripper messages at 1 kHz, two objects at 10 Hz; returns its size (B)."""
    from msg_adapters.bags import pose_stamped, POSE_STAMPED, START_NS, STORAGES, TYPESTORE
    from rosbags.rosbag2 import Writer

    # PoseStamped CDR, frame_id 'world': stamp at payload bytes 0-8, pose at 24-80
    template = bytearray(TYPESTORE.serialize_cdr(
        pose_stamped(0, 'world', (0, 0, 0), (0, 0, 0, 1)), POSE_STAMPED))

    def raw(t_ns, pose):
        struct.pack_into('<iI', template, 4, t_ns // 10**9, t_ns % 10**9)
        struct.pack_into('<7d', template, 4 + 24, *pose)
        return bytes(template)

    with Writer(Path(path), version=9, storage_plugin=STORAGES[storage]) as writer:
        gripper = writer.add_connection('/gripper/pose', POSE_STAMPED, typestore=TYPESTORE)
        objects = [writer.add_connection(f'/object_{o}/pose', POSE_STAMPED, typestore=TYPESTORE)
                   for o in 'ab']
        for k in range(-5, n // 100 + 1):  # objects at 10 Hz from 0.5 s before
            t_ns = START_NS + k * 100_000_000
            for i, conn in enumerate(objects):
                writer.write(conn, t_ns - 1, raw(t_ns - 1, (0.3 * i, 0.2, 0.0, 0, 0, 0, 1)))
            for j in range(100 if 0 <= k < n // 100 else 0):
                t = (k * 100 + j) / 1000.0
                t_ns = START_NS + k * 100_000_000 + j * 1_000_000
                writer.write(gripper, t_ns, raw(t_ns, (0.2 * np.sin(t / 5), 0.1 * t / 1000, 0.3,
                                                       0, 0, 0, 1)))
    return sum(f.stat().st_size for f in Path(path).iterdir())


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--messages', type=int, default=1_000_000)
    parser.add_argument('--storage', default='mcap', choices=('mcap', 'sqlite3'))
    parser.add_argument('--keep', help='write the bag here and keep it')
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(args.keep or tmp) / 'large'
        size = write_large_bag(bag, args.messages, args.storage)
        out = subprocess.run([sys.executable, '-c', CHILD, str(bag)], check=True,
                             capture_output=True, text=True).stdout.split()
    seconds, rss, samples = float(out[0]), float(out[1]), int(out[2])
    print(f'{args.messages} gripper messages ({args.storage}, {size / 2**20:.0f} MB): '
          f'read in {seconds:.1f} s, peak RSS {rss:.0f} MB, {samples} samples')


if __name__ == '__main__':
    main()
