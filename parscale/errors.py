"""The errors parscale raises: each names what went wrong and what is allowed."""


class InputError(ValueError):
    """Bad input (a case, a property, an array): names the field and the allowed values."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}")


class StabilityError(RuntimeError):
    """An integrator was asked for a time step beyond its stability limit."""


class DivergenceError(RuntimeError):
    """The solution stopped being finite or bounded; nothing is written."""
