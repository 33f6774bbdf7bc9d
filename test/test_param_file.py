"""A parameter file is checked before any node starts: every problem is one line that names it."""
from __future__ import annotations

import pytest

from pedsem_ros.cli.main import main as pedsem
from pedsem_ros.live import NODES, node_class
from pedsem_ros.nodes.param_file import ParamFileError, check_params_file

CLASSES = [node_class(role) for role in NODES]


@pytest.mark.parametrize('text, expected', [
    ('tracker_node: {ros__parameters: {max_coast_time: 1}}\n',
     'tracker_node.max_coast_time: 1 is an integer, but the parameter is a double: write 1.0'),
    ('tracker_node: {ros__parameters: {max_coast_time: 99.0}}\n',
     'tracker_node.max_coast_time: max_coast_time=99.0 is above the maximum 30.0'),
    ('tracker_node: {ros__parameters: {max_coast_tme: 1.0}}\n',
     "tracker_node has no parameter 'max_coast_tme'; did you mean max_coast_time"),
    ('trackr_node: {ros__parameters: {}}\n', "no node 'trackr_node' here; did you mean tracker_node"),
    ('tracker_node: {ros__parameters: {publish_markers: "yes"}}\n',
     "'yes' is a string, but the parameter is a bool"),
    ('tracker_node:\n  ros__parameters:\n    max_coast_time: [1.0\n', 'is not valid YAML at line'),
    ('tracker_node: {max_coast_time: 1.0}\n', "section 'tracker_node' needs a ros__parameters mapping"),
])
def test_each_problem_is_one_line_naming_it(tmp_path, text, expected):
    path = tmp_path / 'params.yaml'
    path.write_text(text)
    with pytest.raises(ParamFileError) as caught:
        check_params_file(path, CLASSES)
    assert expected in str(caught.value) and '\n' not in str(caught.value)


def test_shipped_files_and_wildcards_pass(tmp_path):
    from pedsem_ros.nodes.base import config_path
    for role in NODES:
        check_params_file(config_path(node_class(role).CONFIG_NAME), CLASSES)
    path = tmp_path / 'params.yaml'
    path.write_text('/**: {ros__parameters: {use_sim_time: true, map_frame: map, some_other_nodes_param: 3}}\n')
    check_params_file(path, CLASSES)
    with pytest.raises(ParamFileError, match='cannot read'):
        check_params_file(tmp_path / 'missing.yaml', CLASSES)


@pytest.mark.parametrize('command', ['live', 'replay'])
def test_a_bad_parameter_file_stops_live_and_replay_with_one_line(tmp_path, capfd, command):
    path = tmp_path / 'params.yaml'
    path.write_text('aggregator_node: {ros__parameters: {min_points: -3}}\n')
    if command == 'live':
        args = ['live', '--params', str(path)]
    else:
        from pedsem_ros.sim.track_level import generate_track_dataset
        generate_track_dataset('campus', tmp_path / 'data', duration_s=60.0, seed=1)
        args = ['replay', str(tmp_path / 'data' / 'bag'), '--out', str(tmp_path / 'out'), '--params', str(path)]
    assert pedsem(args) == 1
    err = capfd.readouterr().err
    assert 'Traceback' not in err and err.count('\n') == 1, err
    assert 'aggregator_node.min_points: min_points=-3 is below the minimum' in err
    assert not (tmp_path / 'out').exists() and not (tmp_path / 'out.failed').exists()


def test_a_node_executable_with_a_bad_parameter_says_so_in_one_line(capfd):
    from pedsem_ros.nodes.tracker import main
    assert main(['tracker_node', '--ros-args', '-p', 'max_coast_time:=99.0']) == 1
    err = capfd.readouterr().err
    assert err.count('\n') == 1 and 'Traceback' not in err, err
    assert err.startswith('tracker_node: error:') and 'max_coast_time' in err
