"""Geometry, pure and vectorised: quaternions, slerp, pan-tilt kinematics (joint angles <-> boresight)."""
