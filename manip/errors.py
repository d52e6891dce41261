"""The one exception type for bad user input; the CLI turns it into one line and exit 2."""


class InputError(ValueError):
    """A value given by the user (payload, name, file, option) is not acceptable.

    The message names the value, what was expected, and what was got. It is always one line
    (whitespace, newlines included, collapses to single spaces), so that a message quoting a
    file's content or a library's error stays one line on stderr.
    """

    def __str__(self) -> str:
        return " ".join(super().__str__().split())
