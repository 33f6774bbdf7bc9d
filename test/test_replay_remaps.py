"""``pedsem replay --remap`` as ``ros2 bag play --remap``: bag topics only, never rcl's remaps."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

from pedsem_ros.bag import BagReader, BagWriter
from pedsem_ros.cli.main import main as pedsem
from pedsem_ros.replay.inputs import ReplayInputError, plan_bags


@pytest.fixture(scope='module')
def renamed(tmp_path_factory) -> Path:
    """Five simulated minutes of completed tracks on /cart/ped_tracks, with the campus prior."""
    import shutil

    from pedsem_ros.sim.track_level import generate_track_dataset
    root = tmp_path_factory.mktemp('tracks')
    generate_track_dataset('campus', root / 'sim', duration_s=600.0, seed=5)
    with BagReader(root / 'sim' / 'bag') as bag, BagWriter(root / 'renamed' / 'bag') as writer:
        for message in bag.messages():
            writer.write('/cart/ped_tracks', message.msg, message.t_ns)
    shutil.copytree(root / 'sim' / 'prior', root / 'renamed' / 'prior')
    return root / 'renamed'


def test_a_remap_of_a_topic_in_no_bag_is_an_error(renamed, tmp_path, capfd):
    plans = plan_bags([renamed / 'bag'], {'cart/ped_tracks': 'pedestrians/completed_tracks'})
    assert plans[0].play == {'/cart/ped_tracks': 'pedestrians/completed_tracks'}
    with pytest.raises(ReplayInputError, match=r"--remap of 'cart/odom': no such topic in the bags"):
        plan_bags([renamed / 'bag'], {'cart/ped_tracks': 'pedestrians/completed_tracks', 'cart/odom': 'odom'})
    out = tmp_path / 'out'
    assert pedsem(['replay', str(renamed / 'bag'), '--out', str(out), '--quiet',
                   '--remap', '/cart/ped_tracks:=pedestrians/completed_tracks', '--remap', '/cart/odom:=odom']) == 1
    err = capfd.readouterr().err
    assert err.count('\n') == 1 and "no such topic in the bags (they have ['cart/ped_tracks'])" in err
    assert not out.exists()


def test_remaps_never_reach_rcl_nor_rename_the_graph_topics(renamed, tmp_path, capfd, monkeypatch):
    """A remap-like word on the command line (which rcl once took as a deprecated remap of the
    graph's own topic) renames nothing: the output bag holds activity/layers by its name."""
    out = tmp_path / 'out'
    argv = ['replay', str(renamed / 'bag'), '--out', str(out), '--quiet', '--domain-id', '76',
            '--remap', 'cart/ped_tracks:=pedestrians/completed_tracks']
    monkeypatch.setattr(sys, 'argv', ['pedsem', *argv, 'activity/layers:=renamed'])
    assert pedsem(argv) == 0
    captured = capfd.readouterr()
    assert 'deprecated' not in captured.err and 'remap rule' not in captured.err, captured.err
    with BagReader(out / 'bag') as bag:
        recorded = set(bag.topics())
    assert '/activity/layers' in recorded and '/semantic/path' in recorded
    assert not any('renamed' in topic or 'cart' in topic for topic in recorded), recorded
