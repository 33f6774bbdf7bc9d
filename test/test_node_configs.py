"""Every node's config/<name>.yaml lists exactly its declared parameters, with the same defaults."""
import ast
import importlib
import inspect
from pathlib import Path

import pytest
import yaml

from pedsem_ros.nodes.base import PedsemNode

REPO = Path(__file__).resolve().parents[1]


def node_modules() -> list[str]:
    tree = ast.parse((REPO / 'setup.py').read_text())
    nodes = next(n for n in ast.walk(tree) if isinstance(n, ast.Assign) and getattr(n.targets[0], 'id', '') == 'NODES')
    return [target.split(':')[0] for target in ast.literal_eval(nodes.value).values()]


def node_class(module_name: str) -> type[PedsemNode]:
    module = importlib.import_module(module_name)
    classes = [c for _, c in inspect.getmembers(module, inspect.isclass)
               if issubclass(c, PedsemNode) and c is not PedsemNode and c.__module__ == module.__name__]
    assert len(classes) == 1, f'{module_name} must define exactly one node class, found {classes}'
    return classes[0]


@pytest.mark.parametrize('module_name', node_modules())
def test_config_matches_declared_parameters(module_name):
    cls = node_class(module_name)
    assert cls.NODE_NAME and cls.CONFIG_NAME, f'{cls.__name__} must set NODE_NAME and CONFIG_NAME'
    path = REPO / 'config' / f'{cls.CONFIG_NAME}.yaml'
    assert path.exists(), f'{path} is missing'
    document = yaml.safe_load(path.read_text())
    assert list(document) == [cls.NODE_NAME], f'{path.name}: top-level key must be {cls.NODE_NAME!r}'
    values = document[cls.NODE_NAME]['ros__parameters']
    declared = {p.name: p for p in cls.PARAMETERS}
    assert set(values) == set(declared), (f'{path.name}: missing {sorted(set(declared) - set(values))}, '
                                          f'unknown {sorted(set(values) - set(declared))}')
    for name, spec in declared.items():
        assert values[name] == spec.default, f'{path.name}: {name} = {values[name]!r}, code says {spec.default!r}'
        assert type(values[name]) is type(spec.default), f'{path.name}: {name} must be written as {spec.default!r}'
        assert spec.check(spec.default) is None, f'{name}: default fails its own check'
        assert spec.description, f'{name} has no description'


@pytest.mark.parametrize('module_name', node_modules())
def test_node_starts_from_its_config_file(ros, module_name, tmp_path, monkeypatch):
    # Nodes that write files (the track store) must not write into the real home or the repo.
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv('ROS_HOME', str(tmp_path / 'ros_home'))
    cls = node_class(module_name)
    path = REPO / 'config' / f'{cls.CONFIG_NAME}.yaml'
    node = cls(context=ros.context, cli_args=['--ros-args', '--params-file', str(path)])
    try:
        for spec in cls.PARAMETERS:
            assert getattr(node.params, spec.name) == spec.default
    finally:
        node.on_shutdown()
        node.destroy_node()
