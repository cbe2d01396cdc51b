"""Exceptions the CLI maps to exit codes: a user mistake (2) and a computation without an
answer (1)."""

__all__ = ["UserInputError", "NoSolution"]


class UserInputError(ValueError):
    """Bad input from the user; the message names the input and the rule it broke."""


class NoSolution(RuntimeError):
    """A computation that ran and found no answer (e.g. no stabilising gain); exit code 1."""
