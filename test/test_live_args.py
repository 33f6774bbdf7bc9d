"""pedsem_ros.live_args: --ros-args split, parameter files merged, relative paths into the data dir."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from pedsem_ros.live_args import (
    default_data_dir,
    effective_parameters,
    resolve_data_paths,
    road_prior_problem,
    split_ros_args,
)


def test_default_data_dir_follows_xdg():
    assert default_data_dir({'XDG_DATA_HOME': '/x/data', 'HOME': '/h'}) == Path('/x/data/pedsem')
    assert default_data_dir({'HOME': '/h'}) == Path('/h/.local/share/pedsem')


def test_split_ros_args_keeps_remaps_and_takes_files_and_values(tmp_path):
    args = split_ros_args(['--ros-args', '--params-file', 'a.yaml', '-r', 'odom:=/cart/odom', '-p',
                           'aggregator_node:timeout:=3.0', '--param', 'x:=1', '--log-level', 'debug', '--'])
    assert args.params_files == [Path('a.yaml')]
    assert args.param_values == [('aggregator_node', 'timeout', '3.0'), ('', 'x', '1')]
    assert args.rest == ['-r', 'odom:=/cart/odom', '--log-level', 'debug']
    with pytest.raises(ValueError, match='name:=value'):
        split_ros_args(['--ros-args', '-p', 'timeout'])
    with pytest.raises(ValueError, match='needs a value'):
        split_ros_args(['--ros-args', '--params-file'])


def test_relative_paths_are_in_the_data_dir_and_later_values_win(tmp_path):
    first, second = tmp_path / 'a.yaml', tmp_path / 'b.yaml'
    first.write_text(yaml.safe_dump({
        '/**': {'ros__parameters': {'road_map_yaml': 'prior/road_map.yaml'}},
        'aggregator_node': {'ros__parameters': {'store_path': 'tracks.sqlite'}},
        'semantic_mapper_node': {'ros__parameters': {'road_links_yaml': 'prior/road_links.yaml',
                                                     'save_directory': '/abs/maps'}}}))
    second.write_text(yaml.safe_dump({'aggregator_node': {'ros__parameters': {'store_path': 'drive2.sqlite'}}}))
    args = split_ros_args(['--params-file', str(first), '--params-file', str(second),
                           '-p', 'activity_learner_node:store_path:=drive2.sqlite'])
    resolved = resolve_data_paths(args, Path('/data'))
    assert resolved == {
        'aggregator_node': {'store_path': '/data/drive2.sqlite'},
        'activity_learner_node': {'store_path': '/data/drive2.sqlite', 'road_map_yaml': '/data/prior/road_map.yaml'},
        'semantic_mapper_node': {'road_map_yaml': '/data/prior/road_map.yaml',
                                 'road_links_yaml': '/data/prior/road_links.yaml'}}   # absolute: unchanged
    assert effective_parameters(args, 'semantic_mapper_node')['save_directory'] == '/abs/maps'
    assert 'does not exist' in road_prior_problem(args, resolved)
    prior = tmp_path / 'data' / 'prior'
    prior.mkdir(parents=True)
    (prior / 'road_map.yaml').write_text('x')
    (prior / 'road_links.yaml').write_text('x')
    assert road_prior_problem(args, resolve_data_paths(args, tmp_path / 'data')) is None
    assert 'not set' in road_prior_problem(split_ros_args([]), {})
