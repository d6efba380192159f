"""The algorithms the arm can learn with, and how each is wired.

Holds :class:`Algorithm` and :data:`ALGORITHMS`, the names ``MultiJointRobot(algorithm=...)``
accepts.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Algorithm:
    """How a named algorithm is wired.

    Attributes:
        rule: The TD rule of each learner (``None``: the model's ``joint_rule``).
        family: ``"rtd"`` (feedback along the chain), ``"independent"`` (each segment alone,
            global reward), ``"local-joint"`` (each alone on its own state, all observing before
            any acts, the reward shared) or ``"joint"`` (one learner for the whole arm).
    """

    rule: str | None
    family: str


#: The algorithm names the model accepts.
ALGORITHMS: dict[str, Algorithm] = {
    "rtd-q": Algorithm("q", "rtd"),
    "rtd-sarsa": Algorithm("sarsa", "rtd"),
    "rtd-sarsa-lambda": Algorithm("sarsa-lambda", "rtd"),
    "rtd-watkins-q-lambda": Algorithm("watkins-q-lambda", "rtd"),
    "rtd-peng-q-lambda": Algorithm("peng-q-lambda", "rtd"),
    "jal": Algorithm(None, "joint"),
    "local-joint": Algorithm(None, "local-joint"),
    "independent-q": Algorithm("q", "independent"),
}


__all__ = ["ALGORITHMS", "Algorithm"]
