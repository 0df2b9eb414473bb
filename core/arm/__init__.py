"""The arm (path -> arm -> trajectory): preset, kinematics, whole-arm collision
(python-fcl), timing (toppra), energy (pinocchio), grasp check (pymunk), and the pipeline that
turns a planned gripper path into a checked, timed joint trajectory. See docs/arm.md.

Importing this package is light: the heavy libraries are imported inside the modules that use them.
"""
