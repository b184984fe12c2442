"""Entry points of `bag_record` and `bag_play`: rosbags is checked before they are imported.

The nodes run without rosbags (docs/truck.md); the bag tools need it, and
where it is missing they say so in one line with exit code 2 instead of an ImportError.
"""
from __future__ import annotations

from forklift_nav.tools.cli import require_rosbags

__all__ = ['bag_play', 'bag_record']


def bag_record() -> int:
    """`ros2 run forklift_nav bag_record` (forklift_nav.nodes.bag_record)."""
    require_rosbags('bag_record')
    from forklift_nav.nodes.bag_record import main
    return main()


def bag_play() -> int:
    """`ros2 run forklift_nav bag_play` (forklift_nav.nodes.bag_play)."""
    require_rosbags('bag_play')
    from forklift_nav.nodes.bag_play import main
    return main()
