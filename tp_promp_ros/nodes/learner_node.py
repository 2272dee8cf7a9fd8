"""learner_node: trains a TP-ProMP from demonstration bags and announces the model file.

Trains at start-up and on ``~/train`` (std_srvs/Trigger) with the current
parameter values; writes ``model_path`` (read-only: fixed at start-up, and
never anything but a regular file) atomically and publishes its absolute
path on the latched ``~/model`` (std_msgs/String) so predictors reload.  Bags
that cannot give a demo are reported by name and skipped; with ``preprocess``
the recordings go through the preprocessing pipeline (cropping or splitting,
resampling, outlier removal, alignment) and its report table is logged; each
demo it drops, repairs (glitch samples) or crops is a WARN line with the numbers.  With
``auto`` (the default) the frame set, the basis size and preprocessing on or
off are chosen by leave-one-demo-out error on the bags' demos, with progress
lines and the candidate table in the log.  With fewer than ``min_demos`` demos
left the training fails with an ERROR line saying why, and the previous model
file stays.

Parameters (see config/learner.yaml and the README's table): bag_path, model_path, gripper_topic,
objects, object_topics.<object>, motion_threshold, n_rbf, rbf_width,
poly_order, learner, orientation, n_components, paired_frames, frames, auto,
preprocess, split_recordings, resample_dt, alignment, outlier_sigma,
speed_threshold, min_demos, outlier_min_set, outlier_max_fraction.
"""

import sys

from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger

from msg_adapters.bags import default_pose_topic
from tp_promp_ros.core.errors import TPProMPError

from .common import LATCHED, Throttle, declare, run
from .training import TrainingConfig, train

DEFAULTS = TrainingConfig(bag_path='', model_path='tp_promp_model.npz')   # as config/learner.yaml


class LearnerNode(Node):

    def __init__(self):
        super().__init__('learner_node')
        self.objects = declare(self, 'objects', list(DEFAULTS.object_topics),
                               'Object names, in model order; each has a pose topic object_topics.<object>.')
        for name in self.objects:
            declare(self, f'object_topics.{name}', default_pose_topic(name),
                    f'geometry_msgs/PoseStamped topic of {name} in the bags.')
        rw = dict(read_only=False)   # re-read by every ~/train
        declare(self, 'bag_path', DEFAULTS.bag_path,
                'A bag, or a directory of bags (one recording per bag; see split_recordings).', **rw)
        # Read-only: a stranger's set_parameters must not choose which file ~/train overwrites.
        declare(self, 'model_path', DEFAULTS.model_path, 'Model file to write (atomically); fixed at start.')
        declare(self, 'gripper_topic', DEFAULTS.gripper_topic,
                'Gripper pose topic in the bags: geometry_msgs/PoseStamped or TransformStamped.', **rw)
        declare(self, 'motion_threshold', DEFAULTS.motion_threshold,
                'Metres the gripper moves from its first pose when the motion starts; object poses are the '
                'robust average of their messages before that.', **rw)
        declare(self, 'n_rbf', DEFAULTS.n_rbf, 'Number of Gaussian basis functions.', **rw)
        declare(self, 'rbf_width', DEFAULTS.rbf_width, 'Basis width in phase units; 0 = the centre spacing.', **rw)
        declare(self, 'poly_order', DEFAULTS.poly_order, 'Polynomial terms up to z^poly_order (-1 = none).', **rw)
        declare(self, 'learner', DEFAULTS.learner, "Weight-distribution learner: 'em' or 'ridge'.", **rw)
        declare(self, 'orientation', DEFAULTS.orientation,
                'Learn position + orientation quaternion (7-D) instead of position only.', **rw)
        declare(self, 'n_components', DEFAULTS.n_components,
                'Mixture components for multi-modal demos: 1 = one ProMP, 0 = chosen by held-out likelihood (1..4).', **rw)
        declare(self, 'paired_frames', DEFAULTS.paired_frames,
                "Also consider each object pair's frame (o->o2), keeping per object the tightest frame.", **rw)
        declare(self, 'frames', DEFAULTS.frames, "Frame set: 'objects' (each object's own frame), 'selected' (per "
                "object its own or a pair frame, the tightest; = paired_frames), 'all' (own and every pair frame).", **rw)
        declare(self, 'auto', DEFAULTS.auto, 'Choose frames, n_rbf and preprocessing on or off by leave-one-demo-out '
                'error on the demos (3 or more); false: use frames, n_rbf and preprocess as set.', **rw)
        declare(self, 'preprocess', DEFAULTS.preprocess,
                'Preprocess the recordings (crop to the motion or split at rests, resample, remove 3-sigma '
                'outliers, align) and log the report; false: one demo per bag as recorded.', **rw)
        declare(self, 'split_recordings', DEFAULTS.split_recordings,
                "With preprocess: split each bag at the gripper's rests into demos '<bag>/0', '<bag>/1', ...", **rw)
        declare(self, 'resample_dt', DEFAULTS.resample_dt,
                'With preprocess: common time step of the demos in seconds (paper: 0.08).', **rw)
        declare(self, 'alignment', DEFAULTS.alignment,
                "With preprocess: 'dtw' (time-warp onto the median-duration demo) or 'normalize' (no warping).", **rw)
        declare(self, 'outlier_sigma', DEFAULTS.outlier_sigma,
                'With preprocess: remove demos whose start or end point is more than this many standard deviations '
                'off, repeatedly; 0 = keep all.', **rw)
        declare(self, 'speed_threshold', DEFAULTS.speed_threshold,
                'With preprocess: m/s; a motion must exceed this gripper speed and lasts while above half of it.', **rw)
        declare(self, 'min_demos', DEFAULTS.min_demos,
                'Fewest demos to train on after reading and preprocessing; fewer: ERROR, model file kept.', **rw)
        declare(self, 'outlier_min_set', DEFAULTS.outlier_min_set,
                'With preprocess: outlier removal runs only on at least this many demos.', **rw)
        declare(self, 'outlier_max_fraction', DEFAULTS.outlier_max_fraction,
                'With preprocess: at most this fraction of the demos is removed as outliers.', **rw)
        self.model_pub = self.create_publisher(String, '~/model', LATCHED)
        self.create_service(Trigger, '~/train', Throttle(self.get_logger()).guard(self._on_train))
        self.last_result = self.train()

    def config(self):
        p = {name: self.get_parameter(name).value for name in (
            'bag_path', 'model_path', 'gripper_topic', 'motion_threshold', 'n_rbf', 'rbf_width', 'poly_order',
            'learner', 'orientation', 'n_components', 'paired_frames', 'frames', 'auto', 'preprocess',
            'split_recordings', 'resample_dt', 'alignment', 'outlier_sigma', 'speed_threshold', 'min_demos',
            'outlier_min_set', 'outlier_max_fraction')}
        topics = {o: self.get_parameter(f'object_topics.{o}').value for o in self.objects}
        return TrainingConfig(object_topics=topics, **p)

    def train(self):
        """Train once; (success, message).  On success the model path is published on ~/model."""
        log = self.get_logger()
        try:
            report = train(self.config(), progress=log.info)
        except TPProMPError as exc:
            log.error(f'training failed: {exc}')
            return False, str(exc)
        for _, reason in report.skipped:
            log.warning(f'skipped {reason}')
        if report.merged:
            log.info('repeated stamps merged (samples per demo): '
                     + ', '.join(f'{name} {n}' for name, n in report.merged.items()))
        for line in report.warnings():
            log.warning(line)
        if report.preprocessing is not None:
            log.info(f'preprocessing:\n{report.preprocessing.format()}')
        if report.validation():
            log.info('\n'.join(report.validation()))
        log.info(report.describe())
        self.model_pub.publish(String(data=report.model_path))
        return True, report.describe()

    def ready_info(self):
        ok, message = self.last_result
        return ('trained: ' if ok else 'untrained: ') + message.splitlines()[0]

    def _on_train(self, request, response):
        response.success, response.message = self.last_result = self.train()
        return response


def main(args=None):
    return run(LearnerNode, args)


if __name__ == '__main__':
    sys.exit(main())
