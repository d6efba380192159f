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


def test_a_helper_called_with_other_names_is_refused():
    with pytest.raises(ValueError, match="_accumulate must be called with the variables"):
        splice(_wrong_names, (_accumulate,))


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
