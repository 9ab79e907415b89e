"""The errors parscale raises: each names what went wrong and what is allowed."""


from pyutils.validation import ValidationError

#: Bad input (a case, a property, an array): names the field (``.field``) and the allowed
#: values. The project's one validation error (:class:`pyutils.validation.ValidationError`, a
#: ValueError) under parscale's name: ``InputError(field, message)`` reads "field: message"
#: unless the message already starts with the field, and the checks of pyutils.validation that
#: parscale uses raise it directly.
InputError = ValidationError


class StabilityError(RuntimeError):
    """An integrator was asked for a time step beyond its stability limit."""


class DivergenceError(RuntimeError):
    """The solution stopped being finite or bounded; nothing is written."""
