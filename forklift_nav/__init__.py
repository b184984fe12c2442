"""forklift_nav: robust configuration control of an autonomous forklift (ROS 2 Jazzy).

The rooms, from the bottom up (each imports only from the rooms before it; README "Layout"):
`params`, `core`, `sim`, `ports`, `nav200`, `plc`, `bags` never import ROS; `ros`, `tools`
and `nodes` do. The top-level modules `scenario`, `replay`, `nav200_emulator` and
`plc_emulator` only keep the documented `python -m forklift_nav.<name>` commands.
"""
