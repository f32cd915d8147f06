"""The one exception type for bad user input: the CLI prints it as one line and exits 2."""


class InputError(ValueError):
    """A value given by the user (or a file it points to) is not what was expected."""
