"""Campus simulator: world, pedestrians, vehicle, sensors and ground truth, written to rosbag2.

The main entry points (imported lazily, so that ``import pedsem_ros.sim`` stays light)::

    from pedsem_ros.sim import load_world, simulate_tracks, generate_sensor_dataset
    world = load_world('campus')                      # config/worlds/campus.yaml
    prior = world.road_prior()                        # int8 occupancy: road 0, non-road 100
    truth = world.ground_truth_layers()               # GridMap: road, path, entrance_exit, crossing, sidewalk
    tracks, labels = simulate_tracks(world, 3600.0, seed=1)
    generate_sensor_dataset(world, 'bags/generated/run', duration_s=60.0, seed=1)

See docs/simulator.md.
"""
from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    'World': 'world', 'WorldError': 'world', 'load_world': 'world', 'list_worlds': 'world',
    'world_path': 'world', 'GROUND_TRUTH_LAYERS': 'world',
    'PedestrianParams': 'pedestrians', 'PedestrianNetwork': 'pedestrians', 'simulate_crowd': 'pedestrians',
    'Crowd': 'pedestrians',
    'PeopleState': 'body',
    'simulate_vehicle': 'vehicle', 'simulate_odometry': 'vehicle', 'simulate_localisation': 'vehicle',
    'VehicleTrajectory': 'vehicle',
    'Scene': 'raycast', 'cast_rays': 'raycast', 'LaserScanner': 'raycast', 'MultiLayerLidar': 'raycast',
    'LaserConfig': 'raycast', 'LidarConfig': 'raycast',
    'Camera': 'camera', 'CameraConfig': 'camera', 'hog_people_detector': 'camera',
    'TrackSimParams': 'track_level', 'simulate_tracks': 'track_level', 'run_track_simulation': 'track_level',
    'generate_track_dataset': 'track_level', 'write_completed_tracks_bag': 'track_level',
    'SensorSimConfig': 'sensor_level', 'generate_sensor_dataset': 'sensor_level',
    'dataset_paths': 'dataset', 'load_ground_truth': 'dataset', 'read_track_labels': 'dataset',
    'TRACK_LABEL_DTYPE': 'dataset',
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        module = importlib.import_module(f'.{_EXPORTS[name]}', __name__)
        return getattr(module, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
