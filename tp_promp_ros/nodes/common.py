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

"""What every node shares: parameter declaration, throttled warnings, QoS profiles, and main()."""

import math
import sys
import time
from typing import Any, Callable, Dict, Hashable, List, Optional, Sequence

from msg_adapters.logtext import printable
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
import rclpy
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              InvalidTopicNameException, NameValidationException,
                              ParameterException, ParameterUninitializedException)
from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor,
                             SingleThreadedExecutor)
from rclpy.expand_topic_name import expand_topic_name
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.validate_full_topic_name import validate_full_topic_name
from tp_promp_ros.core.errors import TPProMPError

from .parameters import first_reason, Spec
from .ros_arguments import refused, RosArgumentsError

#: Latched: a late subscriber still gets the last message (the model path, the last prediction).
LATCHED = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
RELIABILITY = {
    'reliable': ReliabilityPolicy.RELIABLE,
    'best_effort': ReliabilityPolicy.BEST_EFFORT,
}


class ConfigError(TPProMPError):
    """A node parameter has a value the node cannot work with; the message names it."""


#: ROS parameter type of each Python default type.
PARAMETER_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


def descriptor(name: str, spec: Spec, default: Any) -> ParameterDescriptor:
    """
    Return the ParameterDescriptor of ``spec``.

    It carries the type, the description with unit and range, the range
    itself and whether the parameter is read-only.
    """
    if isinstance(default, list):
        kind = (
            ParameterType.PARAMETER_STRING_ARRAY
            if all(isinstance(v, str) for v in default)
            else ParameterType.PARAMETER_DOUBLE_ARRAY
        )
    else:
        kind = PARAMETER_TYPES[type(default)]
    out = ParameterDescriptor(
        name=name, type=kind, description=spec.description(), read_only=spec.read_only
    )
    if spec.low is not None or spec.high is not None:
        if kind == ParameterType.PARAMETER_INTEGER:
            out.integer_range = [
                IntegerRange(
                    from_value=int(spec.low) if spec.low is not None else -(2**63),
                    to_value=int(spec.high) if spec.high is not None else 2**63 - 1,
                    step=1,
                )
            ]
        else:
            out.floating_point_range = [
                FloatingPointRange(
                    from_value=float(spec.low) if spec.low is not None else -math.inf,
                    to_value=float(spec.high) if spec.high is not None else math.inf,
                    step=0.0,
                )
            ]
    return out


def declare(node: Node, name: str, spec: Spec, default: Any = None) -> Any:
    """
    Declare parameter ``name`` as ``spec`` says and return its value.

    The value comes from -p, a params file or the default; ``default``
    replaces ``spec.default`` (the learner's defaults are TrainingConfig's).
    An integer given for a double is that double (:func:`widened`).  A start-up
    value outside the range ends the node with the reason (ConfigError).
    """
    default = spec.default if default is None else default
    described = descriptor(name, spec, default)
    try:
        try:
            node.declare_parameter(name, default, described)
        except InvalidParameterTypeException:
            given = widened(overridden(node, name, default), described.type)
            if given is None:
                raise
            node.declare_parameter(name, given.value, described, ignore_override=True)
    except InvalidParameterValueException as exc:
        raise ConfigError(f'parameter {exc}') from None
    try:
        value = node.get_parameter(name).value
    except ParameterUninitializedException:  # '[]' given: ROS 2 cannot tell an empty list's type
        raise ConfigError(f'parameter {name}: given as an empty list, which has no type in ROS '
                          f'2; expected a value like its default {default!r}') from None
    reason = spec.reason(name, value)
    if reason:
        raise ConfigError(f'parameter {reason}')
    if spec.topic and value and (problem := topic_name_problem(node, value)):
        raise ConfigError(f'parameter {name}: {printable(repr(value))} is not a topic name: '
                          f'{problem}')
    return value


def topic_name_problem(node: Node, topic: str) -> Optional[str]:
    """Return why ``topic`` is no topic name for ``node`` (rcl's reason on one line), or None."""
    try:
        validate_full_topic_name(expand_topic_name(topic, node.get_name(), node.get_namespace()))
    except InvalidTopicNameException as exc:  # "Invalid topic name: <reason>:", then the name
        return str(exc).splitlines()[0].removeprefix('Invalid topic name: ').rstrip(':')
    except ValueError as exc:  # "topic name '<name>' is invalid: <reason>, at <source>"
        return str(exc).split(' is invalid: ', 1)[-1].split(', at /')[0]
    return None


class OneShot:
    """
    A timer that calls ``callback`` once, ``wait`` s of ``clock`` after :meth:`arm`.

    Armed while it waits: unchanged (the first wait stands).
    """

    def __init__(self, node: Node, clock: Any, callback: Callable[[], Any]) -> None:
        self.node, self.clock, self.callback, self.timer = node, clock, callback, None

    def arm(self, wait: float) -> None:
        if self.timer is None:
            self.timer = self.node.create_timer(wait, self._fire, clock=self.clock)

    def _fire(self) -> None:
        self.node.destroy_timer(self.timer)
        self.timer = None
        self.callback()


def overridden(node: Node, name: str, default: Any) -> Parameter:
    """
    Return the value -p or a params file gives parameter ``name``, whatever its type.

    Declared with dynamic typing to read it, then undeclared: rclpy offers the overrides
    no other way.
    """
    node.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True))
    given = node.get_parameter(name)
    node.undeclare_parameter(name)
    return given


def widened(parameter: Parameter, kind: int) -> Optional[Parameter]:
    """
    Return an integer (array) given for a double (array) parameter as its double(s); else None.

    ``-p rate:=30``, ``rate: 30`` in a params file and ``ros2 param set node rate 30`` give
    an integer, which rclpy refuses for a double parameter by its type alone.
    """
    if kind == ParameterType.PARAMETER_DOUBLE and parameter.type_ == Parameter.Type.INTEGER:
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
    if (kind == ParameterType.PARAMETER_DOUBLE_ARRAY
            and parameter.type_ == Parameter.Type.INTEGER_ARRAY):
        return Parameter(parameter.name, Parameter.Type.DOUBLE_ARRAY,
                         [float(v) for v in parameter.value])
    return None


def judge_changes(node: Node, judge: Callable[[List[Parameter]], SetParametersResult]) -> None:
    """
    Have ``judge`` (an on-set callback) take or refuse runtime changes to ``node``'s parameters.

    An integer (array) given for a double (array) parameter is widened first (:func:`widened`).
    """
    def widen(parameters: List[Parameter]) -> List[Parameter]:
        return [(node.has_parameter(p.name)
                 and widened(p, node.describe_parameter(p.name).type)) or p for p in parameters]
    node.add_pre_set_parameters_callback(widen)
    node.add_on_set_parameters_callback(judge)


def checked_changes(
    table: Dict[str, Spec], parameters: Sequence[Parameter]
) -> SetParametersResult:
    """
    Judge ``parameters`` by their Specs in ``table`` (an on-set callback).

    The result carries the first bad value's reason, if any.
    """
    reason = first_reason(table, {p.name: p.value for p in parameters})
    return SetParametersResult(successful=reason is None, reason=reason or '')


def stream_qos(depth: int, reliability: str) -> QoSProfile:
    """Volatile KEEP_LAST QoS for pose streams: ``reliability`` 'reliable' or 'best_effort'."""
    if reliability not in RELIABILITY:
        raise ConfigError(
            f'QoS reliability must be one of {sorted(RELIABILITY)}, got {reliability!r}'
        )
    if depth < 1:
        raise ConfigError(f'QoS depth must be >= 1, got {depth}')
    return QoSProfile(
        depth=depth,
        history=HistoryPolicy.KEEP_LAST,
        reliability=RELIABILITY[reliability],
        durability=DurabilityPolicy.VOLATILE,
    )


def service_qos(depth: int) -> QoSProfile:
    """
    Return the reliable KEEP_LAST QoS of a service's request queue, ``depth`` requests deep.

    A burst up to that size waits its turn instead of being dropped
    unanswered (the default depth is 10).
    """
    if depth < 1:
        raise ConfigError(f'service queue depth must be >= 1, got {depth}')
    return QoSProfile(
        depth=depth,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


class PrintableLogger:
    """
    A node's logger whose every line goes through :func:`printable`.

    Paths, topic content, frame ids and exception texts come from outside: a
    newline in one must not print a second, genuine-looking log line.
    """

    def __init__(self, logger):
        self.logger = logger

    # One call site per severity: rclpy refuses a severity change at the same call site.
    def info(self, text: str) -> None:
        self.logger.info(printable(text))

    def warning(self, text: str) -> None:
        self.logger.warning(printable(text))

    def error(self, text: str) -> None:
        self.logger.error(printable(text))


class Throttle:
    """
    Log each kind of problem at most once per ``period`` seconds.

    Each line says how often the problem recurred meanwhile.
    A bad stream (say NaN poses at 30 Hz) then gives one line every few
    seconds per reason instead of flooding the log, and distinct reasons
    (keys) never hide each other.
    """

    def __init__(self, logger, period=2.0):
        self.logger = logger
        self.period = period
        self._last = {}
        self._suppressed = {}

    def warn(self, key: Hashable, text: str, level: str = 'warning') -> None:
        """
        Log ``text`` at 'warning' (or 'info') level.

        Unless ``key`` was logged less than ``period`` s ago.
        """
        now = time.monotonic()
        if now - self._last.get(key, -float('inf')) < self.period:
            self._suppressed[key] = self._suppressed.get(key, 0) + 1
            return
        repeats = self._suppressed.pop(key, 0)
        self._last[key] = now
        text += f' (and {repeats} more times)' if repeats else ''
        # One call site per severity: rclpy refuses a severity change at the same call site.
        if level == 'info':
            self.logger.info(text)
        else:
            self.logger.warning(text)

    def guard(self, callback: Callable, name: Optional[str] = None) -> Callable:
        """
        Wrap ``callback`` to log (throttled) instead of raising.

        One bad message or request then never kills the node.

        For a service callback (request, response) the response is returned
        as it stands when the callback fails (an empty plan, success false).
        """
        name = name or callback.__name__

        def guarded(*args):
            try:
                return callback(*args)
            except (
                Exception
            ) as exc:  # noqa: BLE001 - the node keeps serving whatever a message does
                self.warn(
                    ('exception', name),
                    f'{name} failed, ignored: {type(exc).__name__}: {printable(exc)}',
                )
                return args[1] if len(args) == 2 else None

        return guarded


def report(logger, ok: bool, text: str) -> None:
    """
    Log an outcome: info when ``ok``, else error.

    Separate call sites: rclpy fixes the severity per call site.
    """
    if ok:
        logger.info(text)
    else:
        logger.error(text)


def run(
    node_factory: Callable[[], Node], args: Optional[List[str]] = None, threads: int = 1
) -> int:
    """
    Run a node as its main(): init, build, print READY, spin, clean up.

    READY is flushed at once, for supervisors and tests; a node with a
    ``when_ready(announce)`` method calls ``announce`` itself when it is ready
    (the learner after its start-up training), the executor spinning meanwhile.
    ``threads`` > 1 spins a MultiThreadedExecutor of that many threads (callbacks
    in a reentrant group then run while another waits).  SIGINT or SIGTERM end
    the node with status 0 (first calling the node's ``stopping()``, if it has one, and
    letting the executor's callbacks end); a bad parameter ends it with status 2 and a
    one-line reason, and so do ROS arguments rcl cannot parse.
    """
    try:
        rclpy.init(args=args)
    except RosArgumentsError as exc:
        return refused(exc)
    node = executor = None
    status = 0
    try:
        node = node_factory()
        built = node

        def announce():
            print(f'READY {built.get_fully_qualified_name()} {built.ready_info()}'.rstrip(),
                  flush=True)
        when_ready = getattr(node, 'when_ready', None)
        if when_ready is None:
            announce()
        else:
            when_ready(announce)
        executor = MultiThreadedExecutor(threads) if threads > 1 else SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (TPProMPError, ParameterException, NameValidationException) as exc:
        print(f'error: {type(exc).__name__}: {exc}', file=sys.stderr, flush=True)
        status = 2
    finally:
        if node is not None:
            # a callback waiting in the executor's threads (the learner's ~/train) ends first,
            # so that its answer goes out before the node it answers from is destroyed
            getattr(node, 'stopping', lambda: None)()
            if executor is not None:
                executor.shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    return status
