"""The one exception type for bad user input; the CLI turns it into one line and exit 2."""


class InputError(ValueError):
    """A value given by the user (payload, name, file, option) is not acceptable.

    The message names the value, what was expected, and what was got.
    """
