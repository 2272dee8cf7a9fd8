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
Start the TP-ProMP learner and predictor with the package's parameter files.

    ros2 launch tp_promp_ros tp_promp.launch.py bag_path:=/my/demo_bags
    ros2 launch tp_promp_ros tp_promp.launch.py model_path:=$HOME/tpp/model.npz use_sim_time:=true

The learner trains on ``bag_path`` at start-up and again on each call of its
``~/train`` service, and writes ``model_path``; the predictor loads the same
``model_path`` at start and whenever the learner announces a new model on
``/learner_node/model``.  The
parameter files default to the installed ``config/learner.yaml`` and
``config/predictor.yaml``; the arguments below override their entries.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch.substitutions import PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'tp_promp_ros'


def generate_launch_description():
    config = PathJoinSubstitution([FindPackageShare(PACKAGE), 'config'])
    arguments = [
        DeclareLaunchArgument('learner_params', default_value=PathJoinSubstitution(
            [config, 'learner.yaml']), description='parameter file of learner_node'),
        DeclareLaunchArgument('predictor_params', default_value=PathJoinSubstitution(
            [config, 'predictor.yaml']), description='parameter file of predictor_node'),
        DeclareLaunchArgument('bag_path', default_value='',
                              description='a demo bag, or a directory of them (one demo per bag)'),
        DeclareLaunchArgument('model_path', default_value='tp_promp_model.npz',
                              description='model file the learner writes and the predictor loads'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='true: both nodes follow /clock (bag_replay --clock)'),
    ]
    # ParameterValue keeps '' and paths as strings instead of parsing them as YAML
    model_path = ParameterValue(LaunchConfiguration('model_path'), value_type=str)
    use_sim_time = ParameterValue(LaunchConfiguration('use_sim_time'), value_type=bool)
    learner = Node(
        package=PACKAGE, executable='learner_node', name='learner_node', output='screen',
        parameters=[LaunchConfiguration('learner_params'), {
            'bag_path': ParameterValue(LaunchConfiguration('bag_path'), value_type=str),
            'model_path': model_path,
            'use_sim_time': use_sim_time,
        }])
    predictor = Node(
        package=PACKAGE, executable='predictor_node', name='predictor_node', output='screen',
        parameters=[LaunchConfiguration('predictor_params'), {
            'model_path': model_path,
            'use_sim_time': use_sim_time,
        }])
    return LaunchDescription([*arguments, learner, predictor])
