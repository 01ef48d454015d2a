"""The package's error types: bad input, and a study file that cannot be run."""


class InputError(ValueError):
    """A non-physical or out-of-range input; the message names the field and its valid range."""


class StudyError(InputError):
    """A study file that cannot be run; the message names the file, the key and the valid range."""
