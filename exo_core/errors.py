"""The errors ``exo`` reports as one line that are not ``ValueError``s, in a module with no
imports, so that the command line can name them before it loads any heavy module.
"""


class BagError(RuntimeError):
    """Raised when a bag cannot be opened, read or written; the message says why."""


class ProcessError(RuntimeError):
    """Raised when a bag cannot be processed at all (the message says why)."""
