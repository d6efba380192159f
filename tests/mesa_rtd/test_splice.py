"""mesa_rtd.compiled.splice: a kernel's pieces written into the one function numba compiles."""

import numpy as np
import pytest
from numba import njit

from mesa_rtd.compiled import splice

SCALE = 3.0


def _scaled(values, i):
    total = 0.0
    for k in range(i + 1):
        total += values[k] * SCALE
    return total


def _accumulate(values, out, i):
    out[i] = _scaled(values, i)


def _loop(values, out):
    for i in range(values.shape[0]):
        _accumulate(values, out, i)
    return out.sum()


def _early(values, i):
    if i > 0:
        return 1.0
    return 0.0


def _wrong_names(values, out):
    for j in range(values.shape[0]):
        _accumulate(values, out, j)
    return out.sum()


def _calls_early(values, i):
    x = _early(values, i)
    return x


def _nothing(values, out):
    out[0] = values[0]


def _assigns_nothing(values, out):
    x = _nothing(values, out)
    return x


def _again(values, i):
    _again(values, i)


def _calls_again(values, i):
    _again(values, i)


def test_the_spliced_function_computes_what_its_pieces_do():
    spliced = splice(_loop, (_accumulate, _scaled))
    values = np.arange(5.0)
    expected = _loop(values, np.zeros(5))
    out = np.zeros(5)
    assert spliced(values, out) == expected
    assert out.tolist() == [3.0 * sum(range(i + 1)) for i in range(5)]
    assert njit(spliced)(values, np.zeros(5)) == expected


def test_no_call_of_a_spliced_helper_is_left():
    spliced = splice(_loop, (_accumulate, _scaled))
    assert "_accumulate" not in spliced.__code__.co_names
    assert "_scaled" not in spliced.__code__.co_names
    assert spliced.__name__ == "_loop"
    assert spliced.__code__.co_filename == __file__


def test_a_helper_called_with_other_names_reads_and_writes_those():
    spliced = splice(_wrong_names, (_accumulate, _scaled))
    values = np.arange(5.0)
    assert njit(spliced)(values, np.zeros(5)) == _wrong_names(values, np.zeros(5))


def _prefix(values, i):
    part = 0.0
    for k in range(i, -1, -1):  # ends at 0, whatever i
        part += values[k]
    return part


def _sum_of_prefixes_spliceable(values):
    """A caller whose loop variable is k, around a helper that loops over a k of its own."""
    total = 0.0
    for k in range(values.shape[0]):
        part = _prefix(values, k)
        total += part * (k + 1)  # reads the caller's k after the helper's loop ran
    return total


def test_a_helpers_own_variables_do_not_overwrite_the_callers():
    """Before helpers' locals were renamed, the helper's k overwrote the caller's k here."""
    spliced = splice(_sum_of_prefixes_spliceable, (_prefix,))
    values = np.arange(1.0, 6.0)
    expected = _sum_of_prefixes_spliceable(values)
    assert expected == sum(sum(values[: k + 1]) * (k + 1) for k in range(5))
    assert spliced(values) == expected
    assert njit(spliced)(values) == expected
    assert "part" in spliced.__code__.co_varnames  # the caller's own, assigned the result


def _passes_an_expression(values, out):
    _accumulate(values, out, 1 + 1)


def _passes_one_variable_twice(values):
    _accumulate(values, values, 0)


@pytest.mark.parametrize("caller", [_passes_an_expression, _passes_one_variable_twice])
def test_a_helper_called_without_one_distinct_variable_a_parameter_is_refused(caller):
    with pytest.raises(ValueError, match="_accumulate must be called with 3 distinct variables"):
        splice(caller, (_accumulate,))


def test_a_helper_that_returns_early_is_refused():
    with pytest.raises(ValueError, match="_early must return once, as its last statement"):
        splice(_calls_early, (_early,))


def test_a_helper_reading_a_global_the_caller_holds_otherwise_is_refused(tmp_path, monkeypatch):
    # A caller in a module of its own, whose SCALE is not the helpers' SCALE.
    (tmp_path / "other_module.py").write_text(
        "from tests.mesa_rtd.test_splice import _accumulate\n"
        "SCALE = 1.0\n\n\n"
        "def caller(values, out, i):\n"
        "    _accumulate(values, out, i)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    import other_module

    with pytest.raises(ValueError, match="_scaled reads the global SCALE"):
        splice(other_module.caller, (_accumulate, _scaled))


def test_a_helper_that_returns_nothing_is_refused_where_its_value_is_taken():
    with pytest.raises(ValueError, match="_nothing returns nothing; call it as a statement"):
        splice(_assigns_nothing, (_nothing,))


def test_a_helper_that_calls_itself_is_refused():
    with pytest.raises(ValueError, match="_again calls itself"):
        splice(_calls_again, (_again,))
