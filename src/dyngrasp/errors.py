"""The one exception type shown to users as a one-line error (CLI exit code 2)."""


class DyngraspError(Exception):
    """Bad input or a missing artifact: the message names the problem and the fix."""
