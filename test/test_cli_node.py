"""``pedsem node NAME`` and ``NAME_node --help``: one node from the command line, its parameters
printed from the declared descriptors without starting anything."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy

from pedsem_ros.cli.main import main as pedsem
from pedsem_ros.live import NODES, node_class


@pytest.mark.parametrize('name', list(NODES))
def test_node_help_lists_every_declared_parameter_with_type_range_and_description(name, capsys):
    assert pedsem(['node', name, '--help']) == 0
    text = capsys.readouterr().out
    cls = node_class(name)
    assert text.splitlines()[0].startswith(cls.NODE_NAME)
    assert f'usage: pedsem node {name} [--ros-args' in text
    for param in cls.PARAMETERS:
        match = re.search(rf'^  {param.name} \(([a-z ]+), default (.*)\)\n      (.*)$', text, re.MULTILINE)
        assert match, param.name
        assert match.group(3) == param.description
        if param.min is not None and param.max is not None:
            assert f'range {param.min:g} .. {param.max:g}' in match.group(2), param.name
        assert ('read-only' in match.group(2)) == param.read_only, param.name
    assert not rclpy.ok()          # nothing was initialised: no node, no graph


def test_node_executable_help_is_the_same_and_starts_nothing(capsys):
    from pedsem_ros.nodes.tracker import main
    assert main(['tracker_node', '--help']) == 0
    text = capsys.readouterr().out
    assert 'usage: tracker_node [--ros-args' in text and 'measurement_std (double, default 0.1, range 0.01 .. 2)' in text
    assert not rclpy.ok()
    assert pedsem(['node']) == 0
    listing = capsys.readouterr().out
    assert all(f'  {name} ' in listing for name in NODES)


def _env(ros) -> dict[str, str]:
    return dict(os.environ, ROS_DOMAIN_ID=str(ros.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                AMENT_PREFIX_PATH=sys.prefix)


def test_pedsem_node_passes_ros_args_to_the_node(tmp_path, ros):
    """``--ros-args -p``: a value out of range is one line and exit 1; a good one runs the node,
    which a Ctrl-C stops cleanly."""
    from sensor_msgs.msg import PointCloud2

    from pedsem_ros import topics
    from pedsem_ros.nodes.qos import TRACKS_QOS
    command = [sys.executable, '-m', 'pedsem_ros.cli.main', 'node', 'aggregator', '--ros-args']
    bad = subprocess.run([*command, '-p', 'timeout:=-1.0'], env=_env(ros), capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 1 and 'Traceback' not in bad.stderr
    assert 'timeout' in bad.stderr and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
    store = tmp_path / 'drive.sqlite'
    log_path = tmp_path / 'node.log'
    with open(log_path, 'w') as log:
        proc = subprocess.Popen([*command, '-p', f'store_path:={store}'], env=_env(ros), stdout=log,
                                stderr=subprocess.STDOUT)
        try:
            probe = ros.node('probe')
            probe.create_subscription(PointCloud2, topics.COMPLETED_TRACKS, lambda msg: None, TRACKS_QOS)
            assert ros.spin_until(lambda: probe.count_publishers(topics.COMPLETED_TRACKS) >= 1, timeout=60), \
                log_path.read_text()
            proc.send_signal(signal.SIGINT)
            assert proc.wait(timeout=60) == 0, log_path.read_text()
        finally:
            if proc.poll() is None:
                proc.kill()
    assert 'Traceback' not in log_path.read_text()
    assert Path(store).exists()
