"""The one exception heurl raises for bad input, so callers can tell it from a bug."""


class ConfigError(ValueError):
    """Bad input found before any run starts.

    The message names the offending field (as a dotted path, e.g. ``env.desc[3]``) and says
    how to fix it.
    """

    def __init__(self, field: str, problem: str, fix: str | None = None):
        self.field = field
        self.problem = problem
        self.fix = fix
        message = f"{field}: {problem}"
        if fix:
            message += f" ({fix})"
        super().__init__(message)
