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
Regenerate the sample bags and the replay golden file.

The bags go to tp_promp_ros/data/sample_bags, the golden file to test/data/replay_golden.json.

    .venv/bin/python bench/make_sample_bags.py [--golden-only]

Demo bags: the 8 embedded training demos (tp_promp_ros.datasets.sample_data), one
mcap bag each, gripper at 30 Hz, objects at 10 Hz from 0.5 s before the motion,
with 1 mm / 0.5 degree object-pose noise (seeded) so the learner's robust
average has work to do.

Object-pose bag: SCENE_SPECS, each held 1 s at 10 Hz, consecutive scenes
differing in one object only, so each scene change gives exactly one new
prediction whatever the message interleaving.

Golden file: the model GOLDEN_TRAINING learns from the demo bags (the same
code as learner_node) predicts each scene at GOLDEN_PREDICTOR['n_points']
phases; stamps as the predictor makes them (start = the scene's first stamp).
Run it again after a deliberate change of the core math.  --golden-only keeps
the bags and only recomputes the golden file.
"""

import argparse
import json
from pathlib import Path
import shutil
import sys
import tempfile

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from msg_adapters.bags import demo_bag_messages  # noqa: E402
from msg_adapters.bags import scene_stream_messages  # noqa: E402
from msg_adapters.bags import START_NS  # noqa: E402
from msg_adapters.bags import write_bag  # noqa: E402
import numpy as np  # noqa: E402
from tp_promp_ros.datasets.sample_bags import DEMO_BAGS  # noqa: E402
from tp_promp_ros.datasets.sample_bags import FRAME_ID  # noqa: E402
from tp_promp_ros.datasets.sample_bags import GRIPPER_TOPIC  # noqa: E402
from tp_promp_ros.datasets.sample_bags import OBJECT_BAG  # noqa: E402
from tp_promp_ros.datasets.sample_bags import OBJECT_TOPICS  # noqa: E402
from tp_promp_ros.datasets.sample_data import load_sample_demos  # noqa: E402
from tp_promp_ros.nodes.training import train  # noqa: E402
from tp_promp_ros.nodes.training import TrainingConfig  # noqa: E402

#: The replay test's golden predictions (source tree only: tests read it, the package never does).
REPLAY_GOLDEN = ROOT / 'test' / 'data' / 'replay_golden.json'
OBJECT_NOISE = (0.001, np.deg2rad(0.5))
SCENE_RATE_HZ = 10.0
SCENE_HOLD_S = 1.0
#: (object_a from, object_b from): 'train_<i>' or 'test' picks that sample demo's object pose.
SCENE_SPECS = [('train_0', 'train_0'), ('test', 'train_0'), ('test', 'test'), ('train_1', 'test'),
               ('train_1', 'train_1')]
#: The sample demos are clean (no rests, no outliers): the golden model is fit on them as recorded.
GOLDEN_TRAINING = {'n_rbf': 8, 'learner': 'em', 'preprocess': False, 'auto': False}
GOLDEN_PREDICTOR = {'n_points': 50, 'fixed_frame': FRAME_ID}


def scenes():
    train_demos, test = load_sample_demos()
    source = {f'train_{i}': d for i, d in enumerate(train_demos)} | {'test': test}
    return [{'object_a': source[a].frames['object_a'], 'object_b': source[b].frames['object_b']}
            for a, b in SCENE_SPECS]


def write_bags():
    train_demos, _ = load_sample_demos()
    for path in (DEMO_BAGS, OBJECT_BAG):
        shutil.rmtree(path, ignore_errors=True)
    DEMO_BAGS.mkdir(parents=True)
    for i, demo in enumerate(train_demos):
        write_bag(
            DEMO_BAGS / demo.name,
            demo_bag_messages(demo, GRIPPER_TOPIC, OBJECT_TOPICS, FRAME_ID,
                              object_noise=OBJECT_NOISE, seed=i))
    write_bag(
        OBJECT_BAG,
        scene_stream_messages(scenes(), OBJECT_TOPICS, FRAME_ID, SCENE_RATE_HZ, SCENE_HOLD_S))


def golden():
    with tempfile.TemporaryDirectory() as tmp:
        report = train(
            TrainingConfig(str(DEMO_BAGS), str(Path(tmp) / 'model.npz'), GRIPPER_TOPIC,
                           OBJECT_TOPICS, **GOLDEN_TRAINING))
    model = report.model
    phases = np.linspace(0.0, 1.0, GOLDEN_PREDICTOR['n_points'])
    offsets = np.rint(phases * model.duration * 1e9).astype(np.int64)
    paths = []
    for s, (spec, scene) in enumerate(zip(SCENE_SPECS, scenes())):
        start_ns = START_NS + int(round(s * SCENE_HOLD_S * 1e9))
        mean, _ = model.predict(scene, phases)
        paths.append({
            'scene': list(spec),
            'start_ns': start_ns,
            'stamps_ns': (start_ns + offsets).tolist(),
            'positions': mean.tolist()
        })
    return {
        'description': 'Paths predictor_node publishes while '
        'tp_promp_ros/data/sample_bags/object_poses is '
        'replayed, with a model learned from tp_promp_ros/data/sample_bags/demos; made by '
        'bench/make_sample_bags.py',
        'training': GOLDEN_TRAINING,
        'predictor': GOLDEN_PREDICTOR,
        'demos': list(report.demos),
        'duration_s': model.duration,
        'paths': paths
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('--golden-only', action='store_true',
                    help='keep the bags, recompute the golden file')
    args = ap.parse_args(argv)
    if not args.golden_only:
        write_bags()
        print(f'wrote {DEMO_BAGS} ({len(list(DEMO_BAGS.iterdir()))} bags) and {OBJECT_BAG}')
    REPLAY_GOLDEN.parent.mkdir(parents=True, exist_ok=True)
    REPLAY_GOLDEN.write_text(json.dumps(golden(), indent=1) + '\n')
    print(f'wrote {REPLAY_GOLDEN}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
