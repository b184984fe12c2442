"""The core: navigation variables, control laws, limits, the controller and its supervisor.

Plain Python on the paper's equations; it never imports ROS, a message package or the plant
model (the controller is meant to be robust to model error, so it must not know the model).
"""
