"""Kinematics on the engine's poses: arrays in, arrays out, nothing about trials or settings.

- :mod:`.poses`: x = R X + t, how far each marker is from its reconstruction, 3-D errors;
- :mod:`.joints`: R_joint = R_proximal^T R_distal and its Cardan angles.
"""
