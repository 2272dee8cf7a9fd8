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

"""predictor_node holds one prediction plan per model and n_points (a node in this process)."""

from msg_adapters.bags import POSE_STAMPED, pose_stamped, TYPESTORE
import numpy as np
from rclpy.parameter import Parameter
from test_nodes_predictor import fit, scene
from tp_promp_ros.core.model_file import save_model
from tp_promp_ros.core.tppromp import PredictionPlan, TPProMP


def test_one_plan_per_model_and_n_points_serves_every_prediction(ros, tmp_path, monkeypatch):
    from tp_promp_ros.nodes.predictor_node import PredictorNode

    built, used = [], []
    at_phases, predict_modes = TPProMP.at_phases, PredictionPlan.predict_modes
    monkeypatch.setattr(TPProMP, 'at_phases',
                        lambda self, phases: built.append(at_phases(self, phases)) or built[-1])
    monkeypatch.setattr(PredictionPlan, 'predict_modes',
                        lambda self, *args: used.append(self) or predict_modes(self, *args))
    save_model(fit(31), tmp_path / 'model.npz')
    node = PredictorNode()  # no model_path: loaded below, from tmp_path
    try:
        node.set_parameters([Parameter('max_rate', Parameter.Type.DOUBLE, 1e6)])
        node.source.root = str(tmp_path)
        ok, message = node.load(str(tmp_path / 'model.npz'))
        assert ok, message
        assert len(built) == 1 and node.source.plan is built[0] and len(built[0].phases) == 100
        poses = scene(3)

        def stream(n):
            now = node.get_clock().now().nanoseconds
            for k in range(n):
                for obj, T in poses.items():
                    b = T.b + [0.01 * k if obj == 'object_a' else 0.0, 0.0, 0.0]
                    msg = pose_stamped(now + k, 'world', b, T.quaternion)
                    node._on_pose(obj, bytes(TYPESTORE.serialize_cdr(msg, POSE_STAMPED)))

        used.clear()
        stream(5)
        assert len(used) >= 5 and {id(p) for p in used} == {id(built[0])}
        assert len(built) == 1  # no plan per prediction
        assert node.set_parameters(
            [Parameter('n_points', Parameter.Type.INTEGER, 40)])[0].successful
        assert len(built) == 2 and node.source.plan is built[1]
        assert np.array_equal(built[1].phases, np.linspace(0.0, 1.0, 40))
        used.clear()
        stream(3)
        assert used and {id(p) for p in used} == {id(built[1])} and len(built) == 2
        # another setting keeps the plan
        assert node.set_parameters(
            [Parameter('min_motion', Parameter.Type.DOUBLE, 0.002)])[0].successful
        assert len(built) == 2 and node.settings.min_motion == 0.002
    finally:
        node.destroy_node()
