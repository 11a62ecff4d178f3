"""Baselines scored with the same metrics as DESCENT: constant velocity and map-following kinematics."""

from descent_pyg.baselines.constant_velocity import ConstantVelocity
from descent_pyg.baselines.map_following import MapFollowing

BASELINES = {"constant_velocity": ConstantVelocity, "map_following": MapFollowing}

__all__ = ["BASELINES", "ConstantVelocity", "MapFollowing"]
