"""The Multi-Joined Robot of the RTD paper (§4): an arm whose segments are learning agents."""

from models.mjr.agents import Segment
from models.mjr.algorithms import ALGORITHMS
from models.mjr.episodes import EpisodeStats
from models.mjr.model import MultiJointRobot

__all__ = ["ALGORITHMS", "EpisodeStats", "MultiJointRobot", "Segment"]
