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

"""ROS 2 nodes: thin rclpy shells over :mod:`tp_promp_ros.core`."""

from .. import single_blas_thread  # noqa: F401  (before numpy loads)
from ..freed_memory import keep_freed_memory  # noqa: I100

# an update's arrays reuse the last one's pages (freed_memory)
keep_freed_memory()
