"""The `forklift_visualizer` node's parameters (`forklift_nav.params.schema`).

The outline is drawn around O_b (the front axle's midpoint, `base_link`): `footprint.front`
ahead of it, the drive wheel at `truck.wheelbase` behind it (the shared value, so the drawing
follows the truck the controller drives) and `footprint.rear_overhang` past that wheel's axis.
The paper gives l and the wheel (Section 5.1) but no outline; the defaults are the outline of
the figures (`tools.plots`: 0.3 m ahead, 0.9 m wide) with the drive wheel (r_r = 0.15 m) and a
0.15 m bumper inside it. Everything is read at start: a drawing needs no run-time tuning.
"""
from __future__ import annotations

from dataclasses import replace

from forklift_nav.core.parameters import WHEELBASE
from forklift_nav.params.schema import Param, Schema

VISUALIZER = Schema('forklift_visualizer', tuple(replace(p, read_only=True) for p in (
    Param('frame_id', 'map', 'frame of pose, path and markers; poses in another are ignored'),
    Param('footprint.front', 0.3, 'the outline reaches this far ahead of O_b', 'm', 0.0, 5.0),
    Param('footprint.rear_overhang', 0.3, 'the outline reaches this far behind the drive '
          "wheel's axis (truck.wheelbase behind O_b)", 'm', 0.0, 5.0),
    Param('footprint.width', 0.9, 'width of the outline', 'm', 0.1, 5.0),
    Param('path.max_poses', 2000, 'the driven path keeps this many poses, the oldest go', '',
          2, 100000),
    Param('path.min_spacing', 0.05, 'a pose joins the path once this far from the last one '
          'that did', 'm', 0.0, 10.0),
    Param('path.min_turn', 0.05, 'or once turned this far from it (turning in place)', 'rad',
          0.0, 3.1416),
    Param('tf.odom_tolerance', 0.1, 'map -> odom: the odom sample used for a pose is at most '
          'this far from its stamp', 's', 0.0, 1.0),
    Param('tf.transform_tolerance', 0.2, 'map -> odom is stamped this far past its pose (as '
          "AMCL's), so that base_link resolves in map until the next pose", 's', 0.0, 2.0),
    WHEELBASE,
)))
