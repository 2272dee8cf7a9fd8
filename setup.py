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

from glob import glob

from setuptools import find_packages
from setuptools import setup

PKG = 'tp_promp_ros'
# Only the command line and the evaluation need these; the nodes never import them.
PLOT = ['matplotlib']                 # figures: `tp-promp demo` / `evaluate`, the pipeline demo
EVALUATION = ['scikit-learn', *PLOT]  # `tp-promp evaluate`: the TP-GMM baseline, the figures

setup(
    name=PKG,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    package_data={PKG: ['data/*.npz', 'data/sample_bags/*/*/*', 'data/sample_bags/*/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PKG]),
        ('share/' + PKG, ['package.xml']),
        ('share/' + PKG + '/config', glob('config/*.yaml')),
        ('share/' + PKG + '/launch', glob('launch/*.launch.py')),
        ('share/' + PKG + '/rviz', glob('rviz/*.rviz')),
    ],
    # what the nodes and msg_adapters import; ROS packages come from package.xml
    install_requires=['setuptools', 'numpy', 'scipy', 'rosbags'],
    zip_safe=True,
    maintainer='tp_promp_ros maintainers',
    maintainer_email='maintainers@tp-promp-ros.invalid',
    description='TP-ProMP trajectory learning and prediction as ROS 2 nodes',
    license='Apache-2.0',
    extras_require={'plot': PLOT, 'evaluation': EVALUATION,
                    'test': ['pytest', 'pytest-timeout', 'pyyaml', *EVALUATION]},
    entry_points={
        'console_scripts': [
            'tp-promp = tp_promp_ros.cli:main',
            'learner_node = tp_promp_ros.nodes.learner_node:main',
            'predictor_node = tp_promp_ros.nodes.predictor_node:main',
            'bag_replay = tp_promp_ros.nodes.bag_replay:main',
        ],
    },
)
