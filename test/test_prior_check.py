"""``check_prior`` and the ``pedsem prior`` commands: usable priors pass, each broken one names its problem."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from pedsem_ros.cli.main import main
from pedsem_ros.priors.local_frame import LocalFrame
from pedsem_ros.priors.network import write_prior
from pedsem_ros.priors.osm import prior_from_osm
from pedsem_ros.semantics.prior_check import check_prior, prior_files
from pedsem_ros.semantics.road_prior import RoadLink, save_road_links

OSM = Path(__file__).parent / 'data' / 'small_town.osm'
ORIGIN = ['47.3769', '8.5417']


@pytest.fixture(scope='module')
def osm_prior(tmp_path_factory):
    directory = tmp_path_factory.mktemp('osm_prior')
    built = prior_from_osm(OSM, LocalFrame(float(ORIGIN[0]), float(ORIGIN[1])), 0.5, margin=10.0)
    write_prior(directory, built.road, built.geometry, built.links)
    return directory, built


def _with_links(tmp_path, osm_prior, links):
    directory, _ = osm_prior
    target = tmp_path / 'prior'
    target.mkdir()
    for name in ('road_map.yaml', 'road_map.pgm'):
        (target / name).write_bytes((directory / name).read_bytes())
    if isinstance(links, str):
        (target / 'road_links.yaml').write_text(links)
    else:
        save_road_links(target / 'road_links.yaml', links)
    return target


def test_a_built_prior_is_usable(osm_prior):
    directory, built = osm_prior
    report = check_prior(*prior_files(directory))
    assert report.usable and not report.problems and not report.warnings
    assert report.link_count == 7 and report.links_on_road == 1.0 and report.links_on_grid == 1.0
    assert report.road_fraction == pytest.approx(np.mean(built.road))
    assert any('7 links' in line for line in report.lines())


def test_links_off_the_road_are_a_problem(tmp_path, osm_prior):
    _, built = osm_prior
    # Every link moved 20 m sideways: beside the roads, still on the grid.
    shifted = [RoadLink(link.link_id, link.width, link.points + [[0.0, 20.0]] if abs(np.ptp(link.points[:, 0])) >
                        abs(np.ptp(link.points[:, 1])) else link.points + [[20.0, 0.0]]) for link in built.links]
    report = check_prior(*prior_files(_with_links(tmp_path, osm_prior, shifted)))
    assert not report.usable and report.links_on_road < 0.5
    assert any('do not describe the same roads' in text for text in report.problems)


def test_links_elsewhere_or_missing_are_problems(tmp_path, osm_prior):
    _, built = osm_prior
    far = [RoadLink(link.link_id, link.width, link.points + 5000.0) for link in built.links]
    report = check_prior(*prior_files(_with_links(tmp_path, osm_prior, far)))
    assert not report.usable and any('no road link passes through' in text for text in report.problems)
    empty = tmp_path / 'empty'
    empty.mkdir()
    (empty / 'road_links.yaml').write_text(yaml.safe_dump({'frame_id': 'map', 'links': []}))
    report = check_prior(osm_prior[0] / 'road_map.yaml', empty / 'road_links.yaml')
    assert not report.usable and any('no road links' in text for text in report.problems)
    (empty / 'road_links.yaml').write_text(yaml.safe_dump({'frame_id': 'odom', 'links': [
        {'id': 'a', 'width': 5.0, 'points': [[0, 0], [10, 0]]}]}))
    report = check_prior(osm_prior[0] / 'road_map.yaml', empty / 'road_links.yaml')
    assert not report.usable and any("frame 'odom', expected 'map'" in text for text in report.problems)
    report = check_prior(tmp_path / 'missing.yaml', tmp_path / 'missing_links.yaml')
    assert not report.usable and len(report.problems) == 2
    assert all('\n' not in text for text in report.problems)


def test_a_mask_without_boundary_is_a_problem(tmp_path):
    from pedsem_ros.core.grid import GridGeometry, save_map_server
    g = GridGeometry(1.0, 10, 10)
    save_map_server(tmp_path / 'road_map.yaml', np.zeros(g.shape, dtype=np.int8), g)
    save_road_links(tmp_path / 'road_links.yaml', [RoadLink('a', 3.0, [[1.0, 5.0], [9.0, 5.0]])])
    report = check_prior(*prior_files(tmp_path))
    assert not report.usable and any('no road boundary' in text for text in report.problems)


def test_extent_overlap(osm_prior):
    directory, built = osm_prior
    on_roads = np.column_stack([np.linspace(-140.0, 140.0, 50), np.zeros(50)])
    report = check_prior(*prior_files(directory), extent_xy=on_roads)
    assert report.usable and report.extent_on_grid == 1.0 and report.extent_on_road == 1.0
    half = np.vstack([on_roads, on_roads + [0.0, 1000.0]])
    report = check_prior(*prior_files(directory), extent_xy=half)
    assert report.usable and report.extent_on_grid == 0.5
    assert any('50 % of the bags' in text for text in report.warnings)
    report = check_prior(*prior_files(directory), extent_xy=on_roads + 1000.0)
    assert not report.usable and any('no position of the bags is on the road map' in text for text in report.problems)


def _odometry_bag(path, xy):
    from nav_msgs.msg import Odometry

    from pedsem_ros.bag import BagWriter
    with BagWriter(path) as bag:
        for index, (x, y) in enumerate(xy):
            msg = Odometry()
            msg.header.frame_id = 'odom'
            msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
            bag.write('/odom', msg, 10 ** 9 + index * 10 ** 8)
    return path


def test_cli_check_with_bags(tmp_path, osm_prior, capsys):
    directory, _ = osm_prior
    route = np.column_stack([np.linspace(-140.0, 140.0, 30), np.zeros(30)])
    good = _odometry_bag(tmp_path / 'good', route)
    assert main(['prior', 'check', str(directory), str(good)]) == 0
    out = capsys.readouterr().out
    assert '30 positions from odometry' in out and 'is usable' in out
    bad = _odometry_bag(tmp_path / 'bad', route + 2000.0)
    assert main(['prior', 'check', str(directory), str(bad)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'no position of the bags is on the road map' in err[0]


def test_cli_builds_priors_and_errors_are_one_line(tmp_path, capsys):
    out = tmp_path / 'prior'
    assert main(['prior', 'from-osm', str(OSM), '--origin', *ORIGIN, '--resolution', '1.0', '--out', str(out)]) == 0
    assert '7 links' in capsys.readouterr().out
    assert check_prior(*prior_files(out)).usable
    # The mask of that prior, through from-mask, is usable too.
    assert main(['prior', 'from-mask', str(out / 'road_map.yaml'), '--out', str(tmp_path / 'again')]) == 0
    assert check_prior(*prior_files(tmp_path / 'again')).usable
    capsys.readouterr()
    (tmp_path / 'a_file').write_text('keep me')
    for argv in (['prior', 'from-osm', str(tmp_path / 'missing.osm'), '--origin', *ORIGIN, '--resolution', '1',
                  '--out', str(tmp_path / 'x')],
                 ['prior', 'from-osm', str(OSM), '--origin', '91', '8', '--resolution', '1', '--out', str(tmp_path / 'x')],
                 ['prior', 'from-osm', str(OSM), '--origin', *ORIGIN, '--resolution', '1', '--out', str(tmp_path / 'a_file')],
                 ['prior', 'from-mask', str(OSM), '--road-value', '1', '--out', str(tmp_path / 'x')],
                 ['prior', 'from-geojson', str(OSM), '--resolution', '1', '--out', str(tmp_path / 'x')],
                 ['prior', 'check', str(tmp_path / 'nowhere')]):
        assert main(argv) == 1, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith('pedsem prior') and 'Traceback' not in err[0], (argv, err)
    assert (tmp_path / 'a_file').read_text() == 'keep me'
    # Usage errors too: one line, exit status 1.
    for argv in (['prior', 'from-osm', str(OSM), '--origin', 'north', '8', '--resolution', '1', '--out', 'x'],
                 ['prior', 'from-osm', str(OSM), '--origin', *ORIGIN, '--resolution', '-1', '--out', 'x'],
                 ['prior', 'from-mask', 'labels.png']):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and 'error:' in err[0], err


def test_bag_positions_prefer_localisation_over_odometry(tmp_path):
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from nav_msgs.msg import Odometry

    from pedsem_ros.bag import BagWriter
    from pedsem_ros.cli.prior import bag_positions
    with BagWriter(tmp_path / 'bag') as bag:
        for index in range(5):
            odom = Odometry()
            odom.pose.pose.position.x = 1000.0 + index
            bag.write('/odom', odom, 10 ** 9 + index)
            pose = PoseWithCovarianceStamped()
            pose.header.frame_id = 'map'
            pose.pose.pose.position.x, pose.pose.pose.position.y = float(index), 2.0
            bag.write('/localization/pose', pose, 10 ** 9 + index)
    xy, source = bag_positions([tmp_path / 'bag'])
    assert source == 'localisation poses'
    assert np.allclose(xy, np.column_stack([np.arange(5.0), np.full(5, 2.0)]))
