"""Errors a user can cause and fix. The CLI prints them without a traceback."""


class InputError(ValueError):
    """Bad user input (a file, an argument, a checkpoint), with the fix in the message.

    Raise it with a message that names the input and says what to do, e.g.
    ``InputError(f"{path}: objects[2].box.size must be positive; got [0, 1, 1]")``.
    """


class SceneFormatError(InputError):
    """A Scene file or dict that does not follow the schema."""
