"""Default topic names of pedsem_ros (docs/interfaces.md). Relative: they resolve in the node's namespace."""

# Inputs from the vehicle stack
SCAN = 'scan'
LIDAR_POINTS = 'lidar/points'
CAMERA_IMAGE = 'camera/image_raw'
CAMERA_IMAGE_COMPRESSED = 'camera/image_raw/compressed'
CAMERA_INFO = 'camera/camera_info'
ODOM = 'odom'
LOCALIZATION_POSE = 'localization/pose'
CLOCK = 'clock'

# Perception chain
DETECTIONS = 'pedestrians/detections'
DETECTION_MARKERS = 'pedestrians/detection_markers'
TRACKED = 'pedestrians/tracked'
TRACK_MARKERS = 'pedestrians/track_markers'
TRACKED_MAP = 'pedestrians/tracked_map'
COMPLETED_TRACKS = 'pedestrians/completed_tracks'

# Activity learning
ACTIVITY_LAYERS = 'activity/layers'
ACTIVITY_SPEED_GRID = 'activity/speed_grid'
ACTIVITY_DIRECTION_MARKERS = 'activity/direction_markers'
ACTIVITY_SUMMARY = 'activity/summary'

# Semantic mapping
ROAD_PRIOR_GRID = 'road_prior/grid'
SEMANTIC_LAYERS = 'semantic/layers'
SEMANTIC_ENTRANCE_EXIT_OBJECTS = 'semantic/entrance_exit_objects'
SEMANTIC_CLASSES = ('path', 'entrance_exit', 'crossing', 'sidewalk')


def semantic_layer_topic(name: str) -> str:
    """``semantic/<name>`` for one of :data:`SEMANTIC_CLASSES`."""
    if name not in SEMANTIC_CLASSES:
        raise ValueError(f'unknown semantic layer {name!r}')
    return f'semantic/{name}'


def semantic_probability_topic(name: str) -> str:
    """``semantic/<name>_probability`` for one of :data:`SEMANTIC_CLASSES`."""
    return semantic_layer_topic(name) + '_probability'


# Simulator ground truth
GT_PEDESTRIANS = 'ground_truth/pedestrians'
GT_PEDESTRIANS_BASE = 'ground_truth/pedestrians_base'
GT_VEHICLE = 'ground_truth/vehicle'
