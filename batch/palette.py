"""The one palette of every figure: a learner has the same colour in every figure of every study.

A learner is an algorithm with, possibly, non-default learner parameters
(``rtd-q max_influence_distance=0 bootstrap=next-decision``, as
:func:`mesa_rtd_batch.figures.with_variants` names it). Its colour is its algorithm's, fixed here
by name, so that ``rtd-q`` is the same red in the paper's sweep, the task variants, the torque
budget, long arms and any-target learning; its variant parameters change the line style and the
marker, so that a learner and its matched control (the same rule without messages,
``max_influence_distance=0``) share a colour and differ in dashes. Every figure module takes its
colours from :func:`style` (``tests/batch/test_palette.py`` checks that none picks its own).
"""

from __future__ import annotations

from matplotlib import colormaps

#: Each registered algorithm's colour. Fixed by name, not by the learners a sweep holds, so that
#: adding a learner to a sweep does not recolour the others. ``jal`` black and ``random`` grey: the
#: reference and the floor every comparison is read against.
_TAB20 = colormaps["tab20"].colors
COLOURS: dict[str, tuple[float, ...]] = {
    "jal": (0.0, 0.0, 0.0),
    "random": (0.55, 0.55, 0.55),
    "independent-q": _TAB20[0],  # blue
    "local-joint": _TAB20[2],  # orange
    "rtd-q": _TAB20[6],  # red
    "rtd-sarsa": _TAB20[13],  # light pink-grey
    "rtd-sarsa-lambda": _TAB20[8],  # purple
    "rtd-watkins-q-lambda": _TAB20[10],  # brown
    "rtd-peng-q-lambda": _TAB20[4],  # green
    "rtd-hysteretic-q": _TAB20[12],  # pink
    "hysteretic-q": _TAB20[16],  # olive
    "lenient-q": _TAB20[18],  # cyan
    "distributed-q": _TAB20[1],  # light blue
    "difference-rewards": _TAB20[3],  # light orange
    "rtd-modular-q": _TAB20[7],  # light red
    "rtd-modular-sarsa-lambda": _TAB20[9],  # light purple
}
#: Colours for algorithms not listed (a plugin's), taken in the order of their names.
_SPARE = [c for c in _TAB20 if c not in COLOURS.values()] + list(colormaps["Dark2"].colors)
#: The reference learners' own line styles.
_FIXED = {"jal": "--", "random": ":"}
#: What makes a learner its own matched control: the same rule with no messages.
_NO_MESSAGES = "max_influence_distance=0"
_MARKERS = ["o", "s", "^", "v", "D", "P", "X", "*", "<", ">"]


def algorithm_of(learner: str) -> str:
    """The algorithm of a learner's name (its first word)."""
    return str(learner).split(" ", 1)[0]


def colour(learner: str) -> tuple[float, ...]:
    """The learner's colour: its algorithm's (:data:`COLOURS`), else a spare one by name."""
    algorithm = algorithm_of(learner)
    if algorithm in COLOURS:
        return COLOURS[algorithm]
    # A stable choice without a registry of every name: the same name, the same spare colour.
    return _SPARE[sum(map(ord, algorithm)) % len(_SPARE)]


def _without_messages_flag(learner: str) -> str:
    return " ".join(word for word in str(learner).split(" ") if word != _NO_MESSAGES)


def style(learner: str, learners: list[str] | None = None) -> dict:
    """Matplotlib keyword arguments (colour, line style, marker) for ``learner``.

    The colour is the algorithm's; a learner without messages (``max_influence_distance=0``)
    is dashed, so that a learner and its matched control share colour and marker and differ
    in dashes; ``jal`` is dashed and ``random`` dotted.

    Args:
        learner: The learner's name: an algorithm, then its non-default parameters.
        learners: Every learner the figure draws. Variants of one algorithm get markers in
            the sorted order of their names with ``max_influence_distance=0`` left out (the
            plain rule a circle); without it, every learner gets a circle.

    Returns:
        ``{"color": …, "linestyle": …, "marker": …}``.
    """
    learner = str(learner)
    algorithm = algorithm_of(learner)
    if learner in _FIXED:
        return {"color": colour(learner), "linestyle": _FIXED[learner], "marker": "o"}
    key = _without_messages_flag(learner)
    same = sorted(
        {_without_messages_flag(n) for n in (learners or []) if algorithm_of(n) == algorithm}
        | {algorithm}
    )
    index = same.index(key) if key in same else 0
    return {
        "color": colour(learner),
        "linestyle": "--" if _NO_MESSAGES in learner.split(" ") else "-",
        "marker": _MARKERS[index % len(_MARKERS)],
    }
