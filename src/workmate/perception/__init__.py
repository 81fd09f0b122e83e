"""Perception: skeleton frames, features, pose sources and the policy for bad frames."""

from workmate.perception.frame import ARM_JOINTS, FINGER_JOINTS, JOINTS, FrameError, PoseFrame

__all__ = ["ARM_JOINTS", "FINGER_JOINTS", "JOINTS", "FrameError", "PoseFrame"]
