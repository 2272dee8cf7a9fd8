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
learner_node: trains a TP-ProMP from demonstration bags and announces the model file.

Trains at start-up and on ``~/train`` (std_srvs/Trigger) with the current
parameter values; writes ``model_path`` (read-only: fixed at start-up, and
never anything but a regular file) atomically and publishes its absolute
path on the latched ``~/model`` (std_msgs/String) so predictors reload.  Bags
that cannot give a demo (whatever the bag library raised) are reported by
name and skipped; with ``preprocess`` the recordings go through the
preprocessing pipeline (cropping or splitting, resampling, outlier removal,
alignment) and its report table is logged; each demo it drops, repairs
(glitch samples) or crops is a WARN line with the numbers.  With ``auto``
(the default) the frame set, the basis size and preprocessing on or off are
chosen by leave-one-demo-out error on the bags' demos, with progress lines
and the candidate table in the log.  With fewer than ``min_demos`` demos left
the training fails with an ERROR line saying why, and the previous model file
stays; so it does when the settings make a model too large to load
(``MAX_WEIGHTS``), when memory runs out, and when the written file would not load.

Training runs in a thread of its own, never on the executor's: parameter
services, ``~/model`` and ``~/train`` answer while it runs.  ``~/train``
answers when its training ends (success and the summary, or the reason); one
called while a training runs answers at once with success false, "busy" and
how long it has been running: it is not queued.  READY is printed when the
start-up training ends.  The model file is only ever replaced by a training
that finished and whose file loads.

Parameters (see config/learner.yaml and the README's table): bag_path, model_path, gripper_topic,
objects, object_topics.<object>, motion_threshold, sample_rate, n_rbf, rbf_width,
poly_order, learner, orientation, n_components, paired_frames, frames, auto,
auto_margin, calibrate_observation, preprocess, split_recordings, resample_dt, alignment,
outlier_sigma, speed_threshold, min_demos, max_demos, training_workers, outlier_min_set,
outlier_max_fraction.
"""

from functools import partial
import signal
import sys
import threading
import time

from msg_adapters import default_pose_topic
from msg_adapters.logtext import printable
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger
from tp_promp_ros.core.errors import TPProMPError
from tp_promp_ros.core.parallel_folds import stop_all

from .common import checked_changes, ConfigError, declare, judge_changes, LATCHED, run, Throttle
from .parameters import LEARNER, Spec
from .training import train, TrainingConfig

DEFAULTS = TrainingConfig(bag_path='', model_path='tp_promp_model.npz')  # as config/learner.yaml
#: TrainingConfig fields set by parameters of the same name (all but the objects and their topics).
TUNABLE = tuple(name for name in LEARNER if name != 'objects')
#: Executor threads: ~/train waits in one while the others answer everything else.
THREADS = 3
#: s between a waiting ~/train's looks at whether the node is shutting down.
SHUTDOWN_POLL_S = 0.1


class LearnerNode(Node):

    def __init__(self):
        super().__init__('learner_node')
        self.objects = declare(self, 'objects', LEARNER['objects'], list(DEFAULTS.object_topics))
        if twice := sorted({o for o in self.objects if self.objects.count(o) > 1}):
            raise ConfigError(f'parameter objects: {twice} given twice; each object once, in '
                              'model order')
        for name in self.objects:
            declare(
                self,
                f'object_topics.{name}',
                Spec(
                    default_pose_topic(name),
                    '-',
                    f'geometry_msgs/PoseStamped ' f'topic of {name} in the bags.',
                    read_only=True,
                ),
            )
        # Every other parameter is re-read by ~/train; model_path is read-only (a stranger's
        # set_parameters
        # must not choose which file ~/train overwrites).
        for name in TUNABLE:
            declare(self, name, LEARNER[name], getattr(DEFAULTS, name))
        judge_changes(self, partial(checked_changes, LEARNER))
        self.model_pub = self.create_publisher(String, '~/model', LATCHED)
        self.create_service(Trigger, '~/train', Throttle(self.get_logger()).guard(self._on_train),
                            callback_group=ReentrantCallbackGroup())
        self._lock = threading.Lock()
        self._training: threading.Thread | None = None
        self._stopping = threading.Event()  # set by stopping(): the node is going away
        self._log_lock = threading.Lock()  # a training's log line, or stopping(), at a time
        self._started = 0.0
        self._announce = None  # READY's printer, from run()
        self._started_up = False  # the start-up training has ended
        self.last_result = (False, 'start-up training running')
        self.start_training(self._startup_done)

    def start_training(self, done) -> str:
        """
        Train in a thread of its own with the current parameters, then call done(success, message).

        Returns '' when it started, else why not (a training is running: busy).
        """
        with self._lock:
            if self._training is not None:
                return (f'busy: a training is running (for {time.monotonic() - self._started:.1f}'
                        ' s); call ~/train again when it has ended')
            config = self.config()

            def work():
                # SIGINT and SIGTERM are the main thread's: blocked here, and so in the
                # validation workers this thread starts (the mask is inherited), which the node
                # stops itself; a signal to the process group would cut them off mid-start too
                signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
                try:
                    result = self.train(config)
                except Exception as exc:  # noqa: BLE001 - a failed training must not stay busy
                    result = (False, f'{type(exc).__name__}: {exc}')
                    self._log('error', f'training failed: {type(exc).__name__}: {printable(exc)}')
                with self._lock:
                    self.last_result, self._training = result, None
                done(*result)
            self._training = threading.Thread(target=work, name='training', daemon=True)
            self._started = time.monotonic()
            self._training.start()
        return ''

    def _startup_done(self, ok, message):
        with self._lock:
            self._started_up, announce = True, self._announce
        if announce is not None:
            announce()

    def when_ready(self, announce):
        """Call ``announce`` once the start-up training has ended (at once if it has)."""
        with self._lock:
            self._announce, ended = announce, self._started_up
        if ended:
            announce()

    def config(self):
        p = {name: self.get_parameter(name).value for name in TUNABLE}
        topics = {o: self.get_parameter(f'object_topics.{o}').value for o in self.objects}
        return TrainingConfig(object_topics=topics, **p)

    def _log(self, level, message):
        """
        Log a training's line at ``level`` ('info', 'warning', 'error') unless the node is going.

        A training the shutdown abandoned (:meth:`stopping`) logs nothing more: its lines would
        reach a logger rclpy is shutting down.
        """
        with self._log_lock:
            if self._stopping.is_set():
                return
            # a call site per severity: rclpy ties a call site to one
            if level == 'error':
                self.get_logger().error(message)
            elif level == 'warning':
                self.get_logger().warning(message)
            else:
                self.get_logger().info(message)

    def train(self, config):
        """Train once; (success, message).  On success the model path is published on ~/model."""
        self._log('info', f'training started on {printable(config.bag_path)}')
        try:
            report = train(config, progress=partial(self._log, 'info'))
        except TPProMPError as exc:
            self._log('error', f'training failed: {exc}')
            return False, str(exc)
        for _, reason in report.skipped:
            self._log('warning', f'skipped {reason}')
        if report.merged:
            self._log('info', 'repeated stamps merged (samples per demo): '
                      + ', '.join(f'{name} {n}' for name, n in report.merged.items()))
        for line in report.warnings():
            self._log('warning', line)
        if report.preprocessing is not None:
            self._log('info', f'preprocessing:\n{report.preprocessing.format()}')
        if report.validation():
            self._log('info', '\n'.join(report.validation()))
        self._log('info', report.describe())
        self.model_pub.publish(String(data=report.model_path))
        return True, report.describe()

    def ready_info(self):
        ok, message = self.last_result
        return ('trained: ' if ok else 'untrained: ') + message.splitlines()[0]

    def _on_train(self, request, response):
        ended = threading.Event()

        def done(ok, message):
            response.success, response.message = ok, message
            ended.set()
        busy = self.start_training(done)
        if busy:
            response.success, response.message = False, busy
            return response
        # a shutdown (SIGINT, SIGTERM) does not wait for the training: this executor thread
        # would hold the process until it ended (the training thread dies with the process,
        # the model file as it was or replaced whole)
        while not ended.wait(SHUTDOWN_POLL_S):
            if self._stopping.is_set():
                response.success, response.message = False, 'the node is shutting down'
                break
        return response

    def stopping(self):
        """
        Answer a waiting ~/train now: the node is about to be destroyed (common.run).

        A training still running is abandoned: its validation's worker pools stop first
        (:func:`.parallel_folds.stop_all`), so the exit waits for no queued fit.
        """
        with self._log_lock:  # no training's log line after this
            self._stopping.set()
        stop_all()


def main(args=None):
    return run(LearnerNode, args, threads=THREADS)


if __name__ == '__main__':
    sys.exit(main())
