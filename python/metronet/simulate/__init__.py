"""Surveys simulated with known truth: [LiQuLi2020]'s rocket-sled field test
(`rocket_sled`) and [Yang2015]'s laser target (`laser_target`)."""

from .laser_target import simulate as laser_target
from .rocket_sled import inject_blunders, rocket_sled, rocket_sled_tables

__all__ = ["inject_blunders", "laser_target", "rocket_sled", "rocket_sled_tables"]
