"""Errors of dataset adapters."""


class DatasetError(ValueError):
    """A dataset folder or file that cannot be used; the message names the file and the reason."""
