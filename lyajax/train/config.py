"""The config validators, re-exported from their home :mod:`lyajax.validation`."""

from lyajax.validation import check_choice, check_positive_int, check_range, check_widths

__all__ = ["check_choice", "check_positive_int", "check_range", "check_widths"]
