"""The four QoS profiles of docs/interfaces.md."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

__all__ = ['SENSOR_QOS', 'STREAM_QOS', 'TRACKS_QOS', 'MAP_QOS']

#: Sensor inputs: best effort, volatile, keep last 5 (rclpy's sensor-data profile).
SENSOR_QOS: QoSProfile = qos_profile_sensor_data

#: Internal streams (detections, tracked pedestrians, localisation, markers).
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

#: Completed tracks: reliable and latched for the last 100 messages (older ones come from the store).
TRACKS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: Grids and summaries: reliable, transient local, depth 1 (like nav2's map_server).
MAP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
