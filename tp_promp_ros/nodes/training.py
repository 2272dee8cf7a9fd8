"""Bags -> demos -> TP-ProMP -> model file: the learner's work, without rclpy.

``learner_node`` is a ROS shell around :func:`train`; this module imports only
the core and :mod:`msg_adapters.bags` (rosbags), so training from bags also
works in a process that never imports rclpy or a ROS message package.
"""

from dataclasses import dataclass, field
from pathlib import Path

from msg_adapters.bags import find_bags, read_demo_bag
from tp_promp_ros.core.basis import Basis
from tp_promp_ros.core.errors import TPProMPError
from tp_promp_ros.core.tppromp import TPProMP

LEARNERS = ('em', 'ridge')


class TrainingError(TPProMPError):
    """Training did not produce a model; the message lists every skipped bag and why."""


@dataclass(frozen=True)
class TrainingConfig:
    """What to read and how to fit.

    bag_path:         one bag, or a directory whose subdirectories are bags (one demo each).
    model_path:       model file to write (atomically; untouched when training fails).
    gripper_topic:    PoseStamped or TransformStamped topic of the gripper.
    object_topics:    object name -> PoseStamped topic of that object (order = the model's object order).
    motion_threshold: metres the gripper must move from its first pose to start the motion;
                      object poses are averaged over the messages before that.
    n_rbf, rbf_width, poly_order: the basis (width 0 = the default, the centre spacing).
    learner:          'em' or 'ridge' ('em' for mixtures).
    orientation:      learn position + quaternion (7-D) instead of position only (3-D).
    n_components:     mixture components for multi-modal demos: 1 = one ProMP, 0 = chosen by held-out likelihood (1..4).
    paired_frames:    also consider each object pair's frame and keep, per object, the tightest one.
    """

    bag_path: str
    model_path: str
    gripper_topic: str = '/gripper/pose'
    object_topics: dict = field(default_factory=lambda: {'object_a': '/object_a/pose', 'object_b': '/object_b/pose'})
    motion_threshold: float = 0.01
    n_rbf: int = 21
    rbf_width: float = 0.0
    poly_order: int = 3
    learner: str = 'em'
    orientation: bool = False
    n_components: int = 1
    paired_frames: bool = False

    def check(self):
        """Raise TrainingError naming the first bad option."""
        if not self.bag_path:
            raise TrainingError('bag_path is empty: give a bag or a directory of bags')
        if not self.model_path:
            raise TrainingError('model_path is empty: give the model file to write')
        if not self.gripper_topic:
            raise TrainingError('gripper_topic is empty')
        if not self.object_topics:
            raise TrainingError('no object frames: give at least one frame name -> pose topic')
        empty = [f for f, t in self.object_topics.items() if not t]
        if empty:
            raise TrainingError(f'object topic of frame(s) {empty} is empty')
        if not self.motion_threshold > 0:
            raise TrainingError(f'motion_threshold must be a positive distance in metres, got {self.motion_threshold}')
        if self.learner not in LEARNERS:
            raise TrainingError(f'learner must be one of {list(LEARNERS)}, got {self.learner!r}')
        if self.rbf_width < 0:
            raise TrainingError(f'rbf_width must be >= 0 (0 = default), got {self.rbf_width}')
        if self.n_components < 0:
            raise TrainingError(f'n_components must be >= 1, or 0 to choose by held-out likelihood, got {self.n_components}')

    def basis(self):
        return Basis(n_rbf=self.n_rbf, width=self.rbf_width or None, poly_order=self.poly_order)


@dataclass(frozen=True)
class TrainingReport:
    """A successful training: the model, where it was written, which bags were used and which skipped."""

    model: TPProMP
    model_path: str
    demos: tuple
    skipped: tuple   # (bag name, reason) pairs

    def describe(self):
        m = self.model
        text = (f'trained on {len(self.demos)} demos {list(self.demos)} -> {self.model_path} '
                f'({m.dim}-D, {m.n_components} component(s), frames {list(m.frame_names)})')
        if self.skipped:
            text += f'; skipped {len(self.skipped)}: ' + '; '.join(reason for _, reason in self.skipped)
        return text


def load_demos(config):
    """(demos, skipped): one demo per readable bag; skipped lists (bag name, reason) for the others."""
    demos, skipped = [], []
    try:
        bags = find_bags(config.bag_path)
    except TPProMPError as exc:
        raise TrainingError(str(exc)) from None
    for bag in bags:
        try:
            demos.append(read_demo_bag(bag, config.gripper_topic, config.object_topics,
                                       config.motion_threshold, config.orientation))
        except TPProMPError as exc:
            skipped.append((bag.name, str(exc)))
    return demos, skipped


def train(config):
    """Read the bags, fit, and save the model atomically; returns a :class:`TrainingReport`.

    Raises :class:`TrainingError` (bad option, fewer than 2 usable demos, a
    fit failure) and leaves any existing model file untouched.
    """
    config.check()
    demos, skipped = load_demos(config)
    reasons = ''.join(f'\n  {reason}' for _, reason in skipped)
    if len(demos) < 2:
        raise TrainingError(f'{len(demos)} usable demo(s) in {config.bag_path}, need at least 2; '
                            f'model file {config.model_path} left untouched{reasons}')
    try:
        model = TPProMP.fit(demos, basis=config.basis(), learner=config.learner,
                            n_components=config.n_components or None, paired_frames=config.paired_frames)
    except TPProMPError as exc:
        raise TrainingError(f'fit failed on {len(demos)} demos: {exc}; '
                            f'model file {config.model_path} left untouched{reasons}') from None
    path = str(Path(config.model_path).resolve())
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    return TrainingReport(model, path, tuple(d.name for d in demos), tuple(skipped))
