"""Validations: each compares the suite with an independent reference and reports checks."""
from .check import Check, compare
from .registry import Figure, Outcome, Validation, register, run_validation, validations

__all__ = [
           "Check",
           "Figure",
           "Outcome",
           "Validation",
           "compare",
           "register",
           "run_validation",
           "validations",
]
