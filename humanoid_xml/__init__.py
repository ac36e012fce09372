"""MJCF files of the SMPL-22 capsule humanoid and the two-person scene (package data).

Filled by the physics layer; locate files with ``importlib.resources.files("humanoid_xml")``.
"""
