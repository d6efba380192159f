"""TD control rules, written once for temporal TD and for Related TD (RTD).

Holds :class:`Feedback`, the message an agent learns from, the base class :class:`TDLearner`
and the shipped rules :class:`QLearning`, :class:`Sarsa`, :class:`SarsaLambda`,
:class:`WatkinsQLambda` and :class:`PengQLambda`.

A learner owns one action-value store and the eligibility traces over its own (state, action)
visits. One time step is:

1. :meth:`TDLearner.start` with the pair (s_t, a_t) it just chose: the traces of earlier pairs
   fade by :meth:`~TDLearner.trace_discount` (γλ; Watkins cuts to 0 after an exploratory
   choice) and (s_t, a_t) becomes the current pair.
2. :meth:`TDLearner.receive` once per message, weight w. For a message (r, value of the next
   agent or state) the error is eq. (4) of the paper, δ = r + γ·v − Q(s_t, a_t), with
   v = :meth:`~TDLearner.next_value` (best value for Q-style rules, the chosen action's value for
   SARSA-style). All messages of a step are measured against the same Q(s_t, a_t), so their
   order does not matter. :meth:`TDLearner.receive_all` takes a step's messages in one call with
   the same arithmetic in the same order (the activation's hot path).
3. :meth:`TDLearner.learn` applies Σ_w α·w·δ once: to the current pair with trace 1 and to every
   earlier eligible pair (s, a) with its trace e(s, a) — eq. (5) and (9) with eligibility
   traces, the RTD error taking the TD error's place in SARSA(λ)'s update.

With λ = 0 every trace fades to 0 at step 1, so each λ rule is its one-step rule exactly.
In plain temporal TD there is one message per step: the reward and the learner's own value of
the next state. In RTD the messages come from the agents this one acted on.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable
from functools import cache
from typing import NamedTuple

from mesa_rtd._validation import check_choice, check_real
from mesa_rtd.values import ActionValues


class Feedback(NamedTuple):
    """A message a learner learns from.

    In RTD (eq. 4) agent B sends it to agent A that acted on it: the reward r and B's values
    for the state s_b that A put it in. In temporal TD it is the reward and the learner's own
    values of its next state.

    Attributes:
        reward: The reward r.
        chosen_value: Q_B(s_b, b) for the action b that was (or will be, in expectation) taken.
        best_value: max over b of Q_B(s_b, b).
    """

    reward: float
    chosen_value: float
    best_value: float

    @classmethod
    def terminal(cls, reward: float) -> Feedback:
        """Feedback on reaching a terminal state: no value follows."""
        return cls(reward, 0.0, 0.0)

    def with_reward(self, reward: float) -> Feedback:
        """The same values with another reward (for rules that credit rewards differently)."""
        return Feedback(reward, self.chosen_value, self.best_value)


TRACE_KINDS = ("accumulating", "replacing")


class TDLearner:
    """Base class of the TD control rules; subclasses override the hooks.

    Hooks (override one or two to make a new rule):

    * :meth:`next_value` — which value of the feedback the error bootstraps from.
    * :meth:`td_error` — how the error is formed from reward, next value and current value.
    * :meth:`step_size` — the learning rate for a given error (e.g. hysteretic learning).
    * :meth:`trace_discount` — how much earlier pairs' traces fade per time step.
    * :meth:`trace_error` — the error applied along the traces (Peng-Q(λ) differs here).

    Args:
        values: The action-value store this learner updates.
        alpha: Learning rate α, in (0, 1].
        gamma: Discount γ, in [0, 1].
        trace_decay: Eligibility discount λ, in [0, 1]; unused by one-step rules.
        traces: ``"accumulating"`` (e += 1 on a visit) or ``"replacing"`` (e = 1).
        trace_cutoff: A sparse store drops traces below this, which bounds its work per step;
            a dense store keeps every trace (its step costs the same either way).
    """

    #: Name used in registries and saved files.
    name = "td"

    def __init__(
        self,
        values: ActionValues,
        *,
        alpha: float = 0.1,
        gamma: float = 0.7,
        trace_decay: float = 0.9,
        traces: str = "accumulating",
        trace_cutoff: float = 1e-4,
    ) -> None:
        self.alpha = check_real("alpha", alpha, low=0.0, high=1.0, low_open=True)
        self.gamma = check_real("gamma", gamma, low=0.0, high=1.0)
        self.trace_decay = check_real("trace_decay", trace_decay, low=0.0, high=1.0)
        self.traces = check_choice("traces", traces, TRACE_KINDS)
        self.trace_cutoff = check_real("trace_cutoff", trace_cutoff, low=0.0, high=1.0)
        self.values = values
        self.state: Hashable | None = None
        self.action: int | None = None
        self.greedy = True
        self._traces = values.new_traces()
        self._reset_step()
        self.last_error = 0.0
        self.guard_steps = 0
        self._reset_range()
        # Which hooks this rule overrides, read once: receive_all calls only those.
        self._hooks = _overrides(type(self))

    # ------------------------------------------------------------------ hooks
    def next_value(self, feedback: Feedback) -> float:
        """The value the error bootstraps from: Q-style rules take the best value."""
        return feedback.best_value

    def td_error(self, reward: float, next_value: float, value: float) -> float:
        """δ = r + γ·next_value − value (eq. 4)."""
        return reward + self.gamma * next_value - value

    def step_size(self, error: float) -> float:
        """The learning rate applied to ``error``."""
        return self.alpha

    def trace_discount(self, greedy: bool) -> float:
        """Factor applied to earlier pairs' traces when a new pair starts; 0 for one-step rules.

        Args:
            greedy: Whether the newly chosen action is greedy.
        """
        return 0.0

    def trace_error(self, feedback: Feedback, next_value: float, error: float) -> float:
        """The error applied to earlier eligible pairs; by default the same δ."""
        return error

    # -------------------------------------------------------------- protocol
    def start(self, state: Hashable, action: int, greedy: bool = True) -> None:
        """Make (state, action) the current pair; earlier traces fade by :meth:`trace_discount`."""
        discount = self.trace_discount(greedy)
        traces = self._traces
        if discount == 0.0:
            traces.clear()
        else:
            replacing = self.traces == "replacing"
            if self.state is not None:
                traces.mark(self.state, self.action, replacing)
            traces.fade(discount, self.trace_cutoff)
            if replacing:
                traces.discard(state, action)
        self.state = state
        self.action = action
        self.greedy = greedy
        self._reset_step()

    def receive(self, feedback: Feedback, weight: float = 1.0) -> float:
        """Take one message for the current pair; it is applied by :meth:`learn`.

        Args:
            feedback: The message.
            weight: Its influence weight (1 for temporal TD; influence_decay^(d−1) in RTD).

        Returns:
            The (unweighted) TD or RTD error δ of this message.
        """
        return self.receive_all(((feedback, weight),))

    def receive_all(self, messages: Iterable[tuple[Feedback, float]]) -> float:
        """Take several ``(feedback, weight)`` messages, exactly as :meth:`receive` one by one.

        The activation hands an agent the messages of a step in one call: the same arithmetic
        in the same order, without a call per message and hook the rule does not override.

        Returns:
            The δ of the last message (0.0 if there were none).
        """
        value = self._value
        if value is None:
            # Every message of a step is measured against Q(s_t, a_t) as it was before learn().
            value = self._value = self.values.get(self.state, self.action)
        bootstrap, own_error, own_rate, own_trace_error = self._hooks
        gamma, alpha = self.gamma, self.alpha
        tracing = bool(self._traces)
        rate_sum, current_sum, trace_sum, abs_sum, weight_sum = self._step
        low, high, slack = self._range
        error = 0.0
        for feedback, weight in messages:
            reward = feedback[0]
            if bootstrap == _BEST:
                next_value = feedback[2]
            elif bootstrap == _CHOSEN:
                next_value = feedback[1]
            else:
                next_value = self.next_value(feedback)
            if own_error:
                error = self.td_error(reward, next_value, value)
            else:
                error = reward + gamma * next_value - value
            target = value + error
            if target > high:
                high = target
            elif target < low:
                low = target
            slack += abs(reward)
            rate = weight * (self.step_size(error) if own_rate else alpha)
            rate_sum += rate
            step = rate * error
            current_sum += step
            if tracing:
                if own_trace_error:
                    trace_error = self.trace_error(feedback, next_value, error)
                    if trace_error is not error:
                        step = weight * self.step_size(trace_error) * trace_error
                trace_sum += step
            abs_sum += weight * abs(error)
            weight_sum += weight
        # One store each: a step's sums and the range live in lists, not in eight attributes.
        self._step = [rate_sum, current_sum, trace_sum, abs_sum, weight_sum]
        self._range = [low, high, slack]
        return error

    def learn(self) -> float:
        """Apply the messages received since :meth:`start`.

        Returns:
            The influence-weighted mean |δ| of those messages (0 if there were none); also kept
            as :attr:`last_error`.
        """
        rate, current_step, trace_step, abs_error, weight = self._step
        if weight == 0.0:
            self.last_error = 0.0
            return 0.0
        state, action, values, traces = self.state, self.action, self.values, self._traces
        guarded = False
        gain = rate * (1.0 + traces.get(state, action))
        if gain > 1.0:
            # Past a gain of 1 the step overshoots Q(s_t, a_t)'s targets, and repeated overshoots
            # grow without bound (alpha near 1 with several messages, or a pair revisited under
            # accumulating traces): scale the step back to the largest that does not overshoot.
            current_step /= gain
            trace_step /= gain
            guarded = True
        # Along the traces the error is Q(s_t, a_t)'s, not each pair's own, so no gain keeps
        # those pairs from overshooting, and at γλ near 1 they diverge. Instead no value leaves
        # the range of what this episode can justify: the values held at its start and the
        # targets given since, widened by the |rewards| given since (a multi-step return
        # reaches that far). Values then grow by at most the rewards, never geometrically.
        low, high, slack = self._range
        low, high = low - slack, high + slack
        if trace_step != 0.0 and traces.apply(values, trace_step, low, high):
            guarded = True
        value = values.get(state, action) + current_step
        if value > high or value < low:
            table_low, table_high = values.value_range()
            low, high = min(low, table_low), max(high, table_high)
            if value > high or value < low:
                value = high if value > high else low
                guarded = True
        values.set(state, action, value)
        if guarded:
            self.guard_steps += 1
        error = self.last_error = abs_error / weight
        self._reset_step()
        return error

    def _reset_step(self) -> None:
        self._value: float | None = None
        # max Q(s_t, ·) before learn(), for rules that read it per message (Peng-Q(λ)).
        self._state_best: float | None = None
        # Σ rate, Σ current-pair step, Σ trace step, Σ w·|δ|, Σ w of the messages so far.
        self._step = [0.0, 0.0, 0.0, 0.0, 0.0]

    def _reset_range(self) -> None:
        # The range learn() keeps values in: [low − slack, high + slack]. It starts at the
        # initial value; values the learner did not write (restored, set by hand) widen it
        # when a step would otherwise stop at it (values.value_range()).
        initial = float(getattr(self.values, "initial_value", 0.0))
        self._range = [initial, initial, 0.0]

    def end_episode(self) -> None:
        """Forget the traces and the current pair: the next episode starts afresh."""
        # Every value is now inside this episode's range, the next episode's starting range.
        low, high, slack = self._range
        self._range = [low - slack, high + slack, 0.0]
        self._traces.clear()
        self.state = None
        self.action = None
        self._reset_step()

    def restore(
        self,
        values: ActionValues,
        eligibility: dict[tuple[Hashable, int], float],
        current: tuple[Hashable, int, bool] | None,
    ) -> None:
        """Take over saved values, traces and current pair (see :mod:`mesa_rtd.persistence`).

        Args:
            values: The action values.
            eligibility: Traces of earlier pairs, as :attr:`eligibility` returns them.
            current: ``(state, action, greedy)`` of the current pair, or ``None`` between episodes.
        """
        traces = values.new_traces()
        for (state, action), e in eligibility.items():
            traces.set(state, action, e)
        self.values = values
        self._traces = traces
        self._reset_range()
        self.state, self.action, self.greedy = (None, None, True) if current is None else current
        self._reset_step()

    # -------------------------------------------------------------- queries
    def current_feedback(self, reward: float) -> Feedback:
        """The message it sends upstream: ``reward`` and its values of the current pair."""
        state = self.state
        return Feedback(reward, self.values.get(state, self.action), self.values.best(state))

    @property
    def eligibility(self) -> dict[tuple[Hashable, int], float]:
        """Traces of the earlier pairs (a copy), not counting the current pair's own mark."""
        return self._traces.as_dict()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(alpha={self.alpha}, gamma={self.gamma}, "
            f"trace_decay={self.trace_decay}, traces={self.traces!r})"
        )


class QLearning(TDLearner):
    """One-step Q-learning: bootstraps from the best next value."""

    name = "q"


class Sarsa(TDLearner):
    """One-step SARSA: bootstraps from the value of the action actually chosen next."""

    name = "sarsa"

    def next_value(self, feedback: Feedback) -> float:  # noqa: D102
        return feedback.chosen_value


class SarsaLambda(Sarsa):
    """SARSA(λ): SARSA with eligibility traces fading by γλ per step."""

    name = "sarsa-lambda"

    def trace_discount(self, greedy: bool) -> float:  # noqa: D102
        return self.gamma * self.trace_decay


class WatkinsQLambda(QLearning):
    """Watkins-Q(λ): Q(λ) whose traces are cut when the next chosen action is exploratory."""

    name = "watkins-q-lambda"

    def trace_discount(self, greedy: bool) -> float:  # noqa: D102
        return self.gamma * self.trace_decay if greedy else 0.0


class PengQLambda(QLearning):
    """Peng-Q(λ): never cuts traces; earlier pairs learn from the greedy state-value error.

    The current pair gets the one-step Q-learning error r + γ·max Q(s′) − Q(s_t, a_t); earlier
    pairs get r + γ·max Q(s′) − max Q(s_t, ·) (Peng & Williams 1996).
    """

    name = "peng-q-lambda"

    def trace_discount(self, greedy: bool) -> float:  # noqa: D102
        return self.gamma * self.trace_decay

    def trace_error(self, feedback: Feedback, next_value: float, error: float) -> float:  # noqa: D102
        best = self._state_best
        if best is None:
            best = self._state_best = self.values.best(self.state)
        return self.td_error(feedback.reward, next_value, best)


_BEST, _CHOSEN, _HOOK = 0, 1, 2


@cache
def _overrides(rule: type[TDLearner]) -> tuple[int, bool, bool, bool]:
    """How ``rule`` bootstraps and which of the error hooks it overrides.

    :meth:`TDLearner.receive_all` calls only the overridden hooks and writes the base ones
    inline: the hot path of a rule that changes one hook pays for that hook alone.
    """
    next_value = rule.next_value
    if next_value is TDLearner.next_value:
        bootstrap = _BEST
    elif next_value is Sarsa.next_value:
        bootstrap = _CHOSEN
    else:
        bootstrap = _HOOK
    return (
        bootstrap,
        rule.td_error is not TDLearner.td_error,
        rule.step_size is not TDLearner.step_size,
        rule.trace_error is not TDLearner.trace_error,
    )


RULES: dict[str, type[TDLearner]] = {
    rule.name: rule for rule in (QLearning, Sarsa, SarsaLambda, WatkinsQLambda, PengQLambda)
}


def make_learner(rule: str, values: ActionValues, **parameters: float | str) -> TDLearner:
    """Build a shipped rule by name (one of :data:`RULES`)."""
    check_choice("rule", rule, RULES)
    return RULES[rule](values, **parameters)
