"""Road priors from what users have: OpenStreetMap extracts, labelled masks, GeoJSON (pure, no ROS).

Every source ends in the same files, ``road_map.yaml`` + ``.pgm`` and ``road_links.yaml``
(docs/interfaces.md, "Road prior"), written by :func:`pedsem_ros.priors.network.write_prior`.
"""
