"""Command-line tools: bringup, send_goal, the scenario and replay command lines, plots."""
