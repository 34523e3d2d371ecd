"""User-facing error types. The CLI prints these as one line (no traceback unless --debug)."""


class PhyshsiError(Exception):
    """Base class of errors caused by user input or environment, not by a bug."""


class ConfigError(PhyshsiError):
    """A config file or override is invalid; the message names the key path and the file."""


class DataError(PhyshsiError):
    """A data file (motion clip, object, checkpoint) is invalid; the message names the file and field."""
