"""The argument checks under their former private name; see :mod:`mesa_rtd.validation`."""

from mesa_rtd.validation import check_choice, check_int, check_real

__all__ = ["check_choice", "check_int", "check_real"]
