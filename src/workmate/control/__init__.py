"""Robot control: the kinematic model of the FANUC LR Mate 200iD/7L."""

from workmate.control.robot import JointLimits, RobotModel, dh_transforms, lr_mate_200id7l

__all__ = ["JointLimits", "RobotModel", "dh_transforms", "lr_mate_200id7l"]
