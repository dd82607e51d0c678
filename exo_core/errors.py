"""The errors ``exo`` reports to a user as one line (exit status 2), all under
:class:`ExoError`; anything else that escapes is a bug and shows its traceback. No imports,
so the command line can name them before it loads a heavy module.
"""


class ExoError(Exception):
    """Base of every error that is the input's or the user's, not the code's."""


class ConfigError(ExoError, ValueError):
    """A configuration problem: a YAML file, a section, a key, a value or a ROS parameter."""


class UsageError(ExoError, ValueError):
    """A command-line argument that names something that is not there."""


class InputError(ExoError, ValueError):
    """Data that cannot be used: a sample, a message, a file's content."""


class BagError(ExoError, RuntimeError):
    """A bag that cannot be opened, read or written; the message says why."""


class ProcessError(ExoError, RuntimeError):
    """A bag that cannot be processed at all (the message says why)."""
