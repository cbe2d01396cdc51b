"""Exceptions for user mistakes; the CLI turns them into a message and exit code 2."""

__all__ = ["UserInputError"]


class UserInputError(ValueError):
    """Bad input from the user; the message names the input and the rule it broke."""
