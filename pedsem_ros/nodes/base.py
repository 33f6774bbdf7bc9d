"""Node scaffolding shared by every pedsem_ros node: declared parameters, validation, error counts, main().

A node lists its parameters once, as :class:`Param` entries in ``PARAMETERS``. The base class
declares them with descriptors (a description and a range), installs an on-set callback that
validates ranges and custom rules, and keeps ``self.params`` up to date. It also provides
:meth:`PedsemNode.count_error`, which logs bad input (throttled) and counts it by reason, and
:func:`run_node`, the Jazzy-correct body of every console script's ``main``.

Defaults live in two places that must agree: ``PARAMETERS`` (so a node built in a test needs no
file) and ``config/<CONFIG_NAME>.yaml`` (what users edit, loaded by :func:`run_node` and
``pedsem live``). ``test/test_node_configs.py`` checks that they agree.

A node module looks like this::

    class DetectorNode(PedsemNode):
        NODE_NAME = 'detector'            # default node name, and the key in the config file
        CONFIG_NAME = 'detector'          # config/detector.yaml
        PARAMETERS = (Param('min_score', 0.5, 'laser score threshold', min=0.0, max=1.0), ...)

        def __init__(self, **kwargs):     # kwargs: context, parameter_overrides, cli_args, namespace
            super().__init__(self.NODE_NAME, **kwargs)
            ...

    def main(args=None):
        return run_node(DetectorNode, args)

and ``config/detector.yaml`` holds ``detector: {ros__parameters: {min_score: 0.5, ...}}`` with every
parameter of ``PARAMETERS`` and the same defaults.
"""
from __future__ import annotations

import collections
import dataclasses
import sys
import threading
import time
import traceback
import types
from collections.abc import Callable, Collection, Sequence
from pathlib import Path
from typing import Any, ClassVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription
from rclpy.timer import Timer

from ..conversions import cdr

__all__ = ['Param', 'PedsemNode', 'CountedPublisher', 'run_node', 'config_path', 'share_directory', 'latched_map',
           'deliveries']

Validator = Callable[[Any], 'str | None']


def latched_map(qos: QoSProfile) -> bool:
    """A depth-1 transient-local profile: a map, of which only the latest matters."""
    return qos.durability == DurabilityPolicy.TRANSIENT_LOCAL and qos.depth == 1


def deliveries(nodes: Sequence[PedsemNode], ignore_topics: Collection[str] = ()) -> dict[str, tuple[int, int]]:
    """``{topic: (deliveries expected, processed)}`` over ``nodes``, for every topic they subscribe
    to but ``ignore_topics``: each message a node published counts once per subscription."""
    subscribers = collections.Counter(t for n in nodes for t in n.subscribed_topics if t not in ignore_topics)
    published: collections.Counter[str] = collections.Counter()
    processed: collections.Counter[str] = collections.Counter()
    for node in nodes:
        inputs, outputs = node.io_snapshot()
        processed.update(inputs)
        published.update(outputs)
    return {t: (published[t] * k, processed[t]) for t, k in subscribers.items()}


#: Topics every node has, left out of the message accounting.
_SYSTEM_TOPICS = frozenset({'/parameter_events', '/rosout'})


@dataclasses.dataclass(frozen=True)
class Param:
    """A declared parameter.

    Args:
        name: parameter name.
        default: default value; its Python type fixes the parameter type (float -> double, int,
            bool, str, list of float/int/str/bool). An empty list needs ``kind``.
        description: what it does, with units.
        min, max: inclusive range for numbers (enforced by ROS and by the on-set callback).
        validator: ``value -> None`` if valid, else an error message.
        read_only: cannot change after start-up.
        kind: explicit ``rclpy.Parameter.Type`` when the default does not determine it.
    """

    name: str
    default: Any
    description: str
    min: float | int | None = None
    max: float | int | None = None
    validator: Validator | None = None
    read_only: bool = False
    kind: Parameter.Type | None = None

    def parameter_type(self) -> Parameter.Type:
        if self.kind is not None:
            return self.kind
        return Parameter.Type.from_parameter_value(self.default)

    def descriptor(self) -> ParameterDescriptor:
        ptype = self.parameter_type()
        text = self.description
        if self.min is not None or self.max is not None:
            text += f' [range {self.min} .. {self.max}]'
        descriptor = ParameterDescriptor(name=self.name, type=ptype.value, description=text,
                                         read_only=self.read_only)
        if self.min is not None and self.max is not None:
            if ptype == Parameter.Type.DOUBLE:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(self.min), to_value=float(self.max), step=0.0)]
            elif ptype == Parameter.Type.INTEGER:
                descriptor.integer_range = [IntegerRange(from_value=int(self.min), to_value=int(self.max), step=1)]
        return descriptor

    def check(self, value: Any) -> str | None:
        """Error message for ``value``, or ``None`` if it is acceptable."""
        numbers = value if isinstance(value, (list, tuple)) else [value]
        for v in numbers:
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                if self.min is not None and v < self.min:
                    return f'{self.name}={value!r} is below the minimum {self.min}'
                if self.max is not None and v > self.max:
                    return f'{self.name}={value!r} is above the maximum {self.max}'
        if self.validator is not None:
            return self.validator(value)
        return None


def share_directory() -> Path | None:
    """The installed share directory of pedsem_ros, or ``None`` when the package is not installed."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:  # pragma: no cover - ament_index_python comes with rclpy
        return None
    try:
        return Path(get_package_share_directory('pedsem_ros'))
    except (PackageNotFoundError, KeyError, ValueError):
        return None


def config_path(config_name: str) -> Path:
    """Path of ``config/<config_name>.yaml``: from the package share, else from the source tree."""
    share = share_directory()
    if share is not None and (share / 'config' / f'{config_name}.yaml').exists():
        return share / 'config' / f'{config_name}.yaml'
    return Path(__file__).resolve().parents[2] / 'config' / f'{config_name}.yaml'


def _reader(msg_type: Any, *, view: bool, raw: bool) -> Callable[[bytes], Any]:
    """``bytes -> what the callback takes``: the bytes, a CDR view, or an rclpy message."""
    if raw:
        return lambda data: data
    if view:
        read = cdr.view_reader(msg_type, deserialize_message)
        if read is None:
            raise ValueError(f'no CDR view of {cdr.type_name(msg_type)}: subscribe to it without view=True')
        return read
    return lambda data: deserialize_message(data, msg_type)


def _one_line(err: BaseException) -> str:
    """``Type: message`` on one line."""
    text = ' '.join(str(err).split())
    return f'{type(err).__name__}: {text}' if text else type(err).__name__


def _raised_at(err: BaseException) -> str:
    """``file.py:line in function`` of the innermost frame of ``err``'s traceback."""
    frames = traceback.extract_tb(err.__traceback__)
    if not frames:
        return 'no traceback'
    last = frames[-1]
    return f'{Path(last.filename).name}:{last.lineno} in {last.name}'


class CountedPublisher:
    """An rclpy ``Publisher`` (:attr:`publisher`) whose :meth:`publish` first tells ``count``
    the topic: the node's published-message accounting, with no patch of rclpy's object."""

    def __init__(self, publisher: Publisher, count: Callable[[str], None]) -> None:
        self.publisher = publisher
        self.topic_name: str = publisher.topic_name
        self._count = count

    def publish(self, msg: Any) -> None:
        """Publish a message object or its serialized bytes, counted."""
        self._count(self.topic_name)
        self.publisher.publish(msg)

    def get_subscription_count(self) -> int:
        return self.publisher.get_subscription_count()

    @property
    def qos_profile(self) -> QoSProfile:
        return self.publisher.qos_profile

    @property
    def msg_type(self) -> Any:
        return self.publisher.msg_type


class PedsemNode(Node):
    """Base class of the pedsem_ros nodes (see the module docstring)."""

    #: Default node name (also the top-level key of its config file); subclasses override.
    NODE_NAME: ClassVar[str] = ''
    #: Parameters of the node; subclasses override.
    PARAMETERS: ClassVar[Sequence[Param]] = ()
    #: Name of the node's file in ``config/`` (without ``.yaml``).
    CONFIG_NAME: ClassVar[str] = ''
    #: Seconds between two log lines of the same error reason.
    ERROR_LOG_PERIOD: ClassVar[float] = 5.0

    def __init__(self, node_name: str, *, input_qos: Callable[[QoSProfile], QoSProfile] | None = None,
                 **kwargs: Any) -> None:
        # Message accounting, set up before Node.__init__, which may already subscribe to /clock.
        # ``pedsem replay`` compares these counts to know when every published message has been
        # processed, so that it can replay as fast as the nodes go without dropping any.
        self._io_lock = threading.Lock()
        self.input_counts: collections.Counter[str] = collections.Counter()
        self.output_counts: collections.Counter[str] = collections.Counter()
        #: Objects told of every counted message: ``published(topic)`` and ``processed(topic)``,
        #: and of work outside the callbacks: ``background_started()``, ``background_finished()``.
        self.io_listeners: list[Any] = []
        self.subscribed_topics: list[str] = []
        self._input_qos = input_qos
        self._inputs_closed = False
        self._background = 0
        #: Held by every subscription and timer callback, and by the shutdown while it flushes
        #: the node, so that a flush never runs beside a callback of the same node.
        self.callback_lock = threading.RLock()
        super().__init__(node_name, **kwargs)
        self._param_specs = {p.name: p for p in self.PARAMETERS}
        self.error_counts: collections.Counter[str] = collections.Counter()
        self._last_error_log: dict[str, float] = {}
        self.params = types.SimpleNamespace()
        declared = self.declare_parameters('', [(p.name, p.default, p.descriptor()) for p in self.PARAMETERS])
        for spec, parameter in zip(self.PARAMETERS, declared):
            problem = spec.check(parameter.value)
            if problem is not None:
                raise ValueError(f'{node_name}: invalid parameter: {problem}')
            setattr(self.params, spec.name, parameter.value)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

    # ---- parameters ---------------------------------------------------------------------------
    def _validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            spec = self._param_specs.get(parameter.name)
            if spec is None:
                continue
            problem = spec.check(parameter.value)
            if problem is not None:
                return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        changed = []
        for parameter in parameters:
            if parameter.name in self._param_specs:
                setattr(self.params, parameter.name, parameter.value)
                changed.append(parameter.name)
        if changed:
            self.on_parameters_changed(changed)

    def on_parameters_changed(self, names: list[str]) -> None:
        """Hook: called after parameters ``names`` changed at run time."""

    # ---- message accounting -----------------------------------------------------------------
    def create_subscription(self, msg_type: Any, topic: str, callback: Callable[[Any], None],
                            qos_profile: QoSProfile | int, *, view: bool = False, raw: bool = False,
                            **kwargs: Any) -> Subscription:
        """``Node.create_subscription`` that decodes defensively and counts processed messages.

        Every subscription takes the serialized bytes and decodes them here, so that no input
        can raise out of the executor: bytes that are not a message of the type (garbage, a
        truncated message, an unknown encapsulation, a length beyond the buffer) are counted as
        ``undecodable``, logged in one line and skipped. An exception the callback raises on a
        message it was given is counted as ``callback_failed`` and logged with where it was
        raised; the node goes on.

        With ``view``, the callback gets a read-only view of the bytes from
        :mod:`pedsem_ros.conversions.cdr` (same field names, several times cheaper than rclpy's
        message objects), for the types that module reads; a payload in another CDR
        encapsulation is deserialised by rclpy. With ``raw``, the callback gets the bytes.

        With an ``input_qos`` policy (given at construction), every profile goes through it first:
        ``pedsem replay`` makes its nodes' inputs reliable and deep
        (:func:`pedsem_ros.replay.qos.replay_input_qos`), so that nothing drops a message.

        After :meth:`close_inputs` messages are counted and not processed.
        """
        if self._input_qos is not None and isinstance(qos_profile, QoSProfile):
            qos_profile = self._input_qos(qos_profile)
        resolved = self.resolve_topic_name(topic)
        self.subscribed_topics.append(resolved)
        type_name = cdr.type_name(msg_type)
        read = _reader(msg_type, view=view, raw=raw)

        def on_bytes(data: bytes) -> None:
            try:
                with self.callback_lock:
                    if self._inputs_closed:
                        return
                    try:
                        msg = read(data)
                    except Exception as err:  # noqa: BLE001 - rclpy raises RMWError, the views CdrError
                        self.count_error('undecodable', f'{resolved}: {len(data)} bytes that are not a '
                                                        f'{type_name} skipped: {_one_line(err)}')
                        return
                    try:
                        callback(msg)
                    except Exception as err:  # noqa: BLE001 - one bad message must not end the node
                        self.count_error('callback_failed', f'{resolved}: a {type_name} message skipped: '
                                                            f'{_one_line(err)} ({_raised_at(err)})')
            finally:
                with self._io_lock:
                    self.input_counts[resolved] += 1
                for listener in self.io_listeners:
                    listener.processed(resolved)

        return super().create_subscription(msg_type, topic, on_bytes, qos_profile, raw=True, **kwargs)

    def create_timer(self, timer_period_sec: float, callback: Callable[[], Any], *args: Any,
                     **kwargs: Any) -> Timer:
        """``Node.create_timer`` whose callback holds :attr:`callback_lock`; an exception it raises
        is counted (``timer_failed``) and logged, and the timer goes on."""
        def locked() -> None:
            with self.callback_lock:
                try:
                    callback()
                except Exception as err:  # noqa: BLE001 - a failing timer must not end the node
                    self.count_error('timer_failed', f'timer {getattr(callback, "__name__", callback)!s} failed: '
                                                     f'{_one_line(err)} ({_raised_at(err)})')
        return super().create_timer(timer_period_sec, locked, *args, **kwargs)

    def close_inputs(self) -> None:
        """From now on, received messages are counted and skipped (shutdown: what the node holds
        is flushed, and nothing new arrives behind it)."""
        self._inputs_closed = True

    def create_publisher(self, msg_type: Any, topic: str, qos_profile: QoSProfile | int,  # type: ignore[override]
                         **kwargs: Any) -> CountedPublisher | Publisher:
        """``Node.create_publisher``, wrapped in a :class:`CountedPublisher` that counts what it
        publishes per resolved topic (not for ``/rosout`` and ``/parameter_events``)."""
        publisher = super().create_publisher(msg_type, topic, qos_profile, **kwargs)
        if publisher.topic_name in _SYSTEM_TOPICS:
            return publisher
        return CountedPublisher(publisher, self._count_published)

    def _count_published(self, topic: str) -> None:
        with self._io_lock:
            self.output_counts[topic] += 1
        for listener in self.io_listeners:
            listener.published(topic)

    def background_started(self) -> None:
        """Work of this node goes on outside its callbacks (a helper process); each call is
        matched by one :meth:`background_finished`, made after the work's results are published."""
        with self._io_lock:
            self._background += 1
        for listener in self.io_listeners:
            listener.background_started()

    def background_finished(self) -> None:
        """One piece of background work has ended (see :meth:`background_started`)."""
        with self._io_lock:
            self._background -= 1
        for listener in self.io_listeners:
            listener.background_finished()

    @property
    def background_pending(self) -> int:
        """Background work started and not finished (its results not yet published)."""
        return self._background

    def io_snapshot(self) -> tuple[dict[str, int], dict[str, int]]:
        """Copies of ``(input_counts, output_counts)``, taken under the lock."""
        with self._io_lock:
            return dict(self.input_counts), dict(self.output_counts)

    # ---- bad input -----------------------------------------------------------------------------
    def count_error(self, reason: str, message: str) -> None:
        """Count one rejected input under ``reason`` and log it (at most once per period per reason).

        Safe from any thread (a helper process's results are handled on a reader thread)."""
        now = time.monotonic()
        with self._io_lock:
            self.error_counts[reason] += 1
            count = self.error_counts[reason]
            last = self._last_error_log.get(reason)
            log = last is None or now - last >= self.ERROR_LOG_PERIOD
            if log:
                self._last_error_log[reason] = now
        if log:
            self.get_logger().error(f'{message} [{reason}: {count} so far]')

    # ---- life cycle ----------------------------------------------------------------------------
    def on_shutdown(self) -> None:
        """Hook: flush state before the node is destroyed (called by run_node and pedsem live)."""


def _with_default_params(args: list[str] | None, node_cls: type[PedsemNode]) -> list[str]:
    """Prepend ``--params-file config/<node>.yaml`` so the user's own files and -p override it."""
    argv = list(sys.argv if args is None else args)
    if not node_cls.CONFIG_NAME:
        return argv
    path = config_path(node_cls.CONFIG_NAME)
    if not path.exists():
        return argv
    return argv[:1] + ['--ros-args', '--params-file', str(path), '--'] + argv[1:]


def run_node(node_cls: type[PedsemNode], args: list[str] | None = None, multithreaded: bool = False) -> int:
    """Body of a node's ``main()``: :func:`pedsem_ros.nodes.compose.run_graph` with this one node
    and its ``config/<node>.yaml`` defaults; bad parameters are one line and exit status 1.
    ``--help`` (before ``--ros-args``) prints the declared parameters and returns 0."""
    from .compose import GraphStartError, run_graph
    from .help import parameter_help, wants_help
    argv = list(sys.argv if args is None else args)
    if wants_help(argv):   # the declared parameters, without starting the node
        sys.stdout.write(parameter_help(node_cls, Path(argv[0]).name if argv else None))
        return 0
    try:
        return run_graph([node_cls], _with_default_params(argv, node_cls), multithreaded=multithreaded)
    except GraphStartError as err:
        print(f'{node_cls.NODE_NAME}: error: {err}', file=sys.stderr)
        return 1
