"""The Multi-Joined Robot of the RTD paper (§4): an arm whose segments are learning agents."""

from mesa_rtd_models.mjr.agents import DifferenceRewardSegment, Segment
from mesa_rtd_models.mjr.algorithms import ALGORITHMS
from mesa_rtd_models.mjr.episodes import EpisodeStats
from mesa_rtd_models.mjr.model import MultiJointRobot

__all__ = ["ALGORITHMS", "DifferenceRewardSegment", "EpisodeStats", "MultiJointRobot", "Segment"]
