"""The Multi-Joined Robot of the RTD paper (§4): an arm whose segments are learning agents."""

from models.mjr.agents import Segment
from models.mjr.model import ALGORITHMS, EpisodeStats, MultiJointRobot

__all__ = ["ALGORITHMS", "EpisodeStats", "MultiJointRobot", "Segment"]
