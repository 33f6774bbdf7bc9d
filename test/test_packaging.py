"""The package is what ROS users expect: package.xml, setup.py, pins, ament index, pure cores."""
import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import pedsem_ros

REPO = Path(__file__).resolve().parents[1]
PKG = REPO / 'pedsem_ros'
#: Packages whose modules must never import rclpy (pure cores).
PURE = ['core', 'perception', 'activity', 'semantics', 'evaluation', 'conversions', 'priors']
#: ... and of those, the ones that must not import ROS message packages either.
MESSAGE_FREE = ['core', 'perception', 'activity', 'semantics', 'evaluation', 'priors']


def setup_py_text() -> str:
    return (REPO / 'setup.py').read_text()


def test_versions_agree():
    root = ET.parse(REPO / 'package.xml').getroot()
    assert root.get('format') == '3' and root.findtext('name') == 'pedsem_ros'
    version = root.findtext('version')
    assert re.search(rf"version='{re.escape(version)}'", setup_py_text())
    assert pedsem_ros.__version__ == version
    assert root.findtext('license') == 'Apache-2.0' and (REPO / 'LICENSE').exists()


def imported_top_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def test_every_message_package_used_is_declared():
    root = ET.parse(REPO / 'package.xml').getroot()
    declared = {e.text for e in root.iter() if e.tag.endswith('depend')}
    used = set()
    for path in PKG.rglob('*.py'):
        for name in imported_top_modules(path):
            top = name.split('.')[0]
            if name.endswith('.msg') or top in ('rclpy', 'ament_index_python'):
                used.add(top)
    assert used, 'no ROS import found'
    assert used <= declared, f'undeclared in package.xml: {sorted(used - declared)}'
    for python_dep in ('python3-numpy', 'python3-scipy', 'python3-sklearn', 'python3-opencv', 'python3-yaml'):
        assert python_dep in declared


#: import name -> package.xml key, for every third-party module the package may import.
PYTHON_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'sklearn': 'python3-sklearn',
               'cv2': 'python3-opencv', 'yaml': 'python3-yaml', 'rosbags': 'python3-rosbags-pip',
               'threadpoolctl': 'python3-threadpoolctl', 'pyproj': 'python3-pyproj', 'osmium': 'python3-osmium'}


def test_every_third_party_import_is_declared():
    root = ET.parse(REPO / 'package.xml').getroot()
    declared = {e.text for e in root.iter() if e.tag.endswith('depend')}
    missing = {}
    for path in PKG.rglob('*.py'):
        for name in imported_top_modules(path):
            top = name.split('.')[0]
            if top in sys.stdlib_module_names or top in ('pedsem_ros', '__future__') or not top:
                continue
            key = PYTHON_KEYS.get(top, top)  # ROS packages import under their own name
            if key not in declared:
                missing.setdefault(key, str(path.relative_to(REPO)))
    assert not missing, f'imported but not in package.xml: {missing}'


def test_requirements_are_pinned_and_complete():
    lines = [ln.split('#')[0].strip() for ln in (REPO / 'requirements.txt').read_text().splitlines()]
    lines = [ln for ln in lines if ln]
    assert all('==' in ln for ln in lines), 'every requirement must be pinned'
    names = {re.split(r'[\[=<>]', ln)[0].lower() for ln in lines}
    assert {'ros-jazzy-rclpy', 'ros-jazzy-common-interfaces', 'numpy', 'scipy', 'scikit-learn',
            'opencv-python-headless', 'rosbags', 'pytest'} <= names
    opencv = next(ln for ln in lines if ln.startswith('opencv-python-headless'))
    assert int(opencv.split('==')[1].split('.')[0]) < 5, 'OpenCV 5 has no HOG people detector'


def test_console_scripts_point_at_main_functions():
    tree = ast.parse(setup_py_text())
    nodes = next(n for n in ast.walk(tree) if isinstance(n, ast.Assign) and getattr(n.targets[0], 'id', '') == 'NODES')
    entries = ast.literal_eval(nodes.value)
    assert set(entries) == {'detector_node', 'tracker_node', 'global_frame_node', 'aggregator_node',
                            'activity_learner_node', 'semantic_mapper_node'}
    for target in list(entries.values()) + ['pedsem_ros.cli.main:main']:
        module_name, func = target.split(':')
        module = __import__(module_name, fromlist=[func])
        assert callable(getattr(module, func)), target


def test_setup_cfg_puts_scripts_where_ros2_run_looks():
    text = (REPO / 'setup.cfg').read_text()
    assert 'script_dir=$base/lib/pedsem_ros' in text and 'install_scripts=$base/lib/pedsem_ros' in text
    assert (REPO / 'resource' / 'pedsem_ros').exists()
    for pattern in ("'resource/' + PACKAGE", "glob('config/*.yaml')", "glob('config/worlds/*.yaml')",
                    "glob('models/*.json')", "['package.xml']"):
        assert pattern in setup_py_text()


def test_share_directory_found_through_ament_index():
    ament = pytest.importorskip('ament_index_python.packages')
    try:
        share = Path(ament.get_package_share_directory('pedsem_ros'))
    except ament.PackageNotFoundError:
        pytest.skip('pedsem_ros is not installed in an ament prefix (run through `make test`)')
    assert (share / 'package.xml').exists() and (share / 'config').is_dir()


@pytest.mark.parametrize('subpackage', PURE)
def test_cores_never_import_rclpy(subpackage):
    for path in (PKG / subpackage).rglob('*.py'):
        tops = {name.split('.')[0] for name in imported_top_modules(path)}
        assert 'rclpy' not in tops, f'{path.relative_to(REPO)} imports rclpy'
        if subpackage in MESSAGE_FREE:
            msgs = {name for name in imported_top_modules(path) if name.endswith('.msg')}
            assert not msgs, f'{path.relative_to(REPO)} imports message packages {msgs}'


def test_console_scripts_are_on_path_and_where_ros2_run_looks():
    """``make setup`` leaves every console script runnable from the venv's bin/ (on PATH) and in
    lib/pedsem_ros/ (``ros2 run``), whichever of the two the install wrote it into."""
    prefix = Path(sys.prefix)
    if not (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'pedsem_ros').exists():
        pytest.skip('pedsem_ros is not installed in this prefix (run through `make test`)')
    names = re.findall(r"'(\w+_node)': 'pedsem_ros\.nodes", setup_py_text()) + ['pedsem']
    assert len(names) == 7
    for name in names:
        for where in (prefix / 'bin' / name, prefix / 'lib' / 'pedsem_ros' / name):
            assert where.exists(), f'{where} is missing or a dangling link'
            assert where.resolve().read_text().startswith('#!'), where
