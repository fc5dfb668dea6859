"""Exceptions raised by flexquant.

Every error is a :class:`FlexquantError`. Errors caused by a parameter are also
:class:`ValueError` and carry the offending parameter's dotted name in
``.name`` (for example ``"plant.EI"`` or ``"controller.mu.3"``).
"""

from __future__ import annotations

from typing import Any


class FlexquantError(Exception):
    """Root of every flexquant exception. Extra facts are attributes.

    Parameters
    ----------
    message : str
        The error's text, as ``str(exc)`` shows it.
    **info
        Facts about the failure; each is also an attribute of the exception
        (``exc.t``, ``exc.name``, ...), and all of them are ``exc.info``.
    """

    def __init__(self, message: str, **info: Any) -> None:
        super().__init__(message)
        self.info = info
        for key, value in info.items():
            setattr(self, key, value)


class InvalidParameterError(FlexquantError, ValueError):
    """A parameter is outside its allowed range; ``.name`` names it.

    Parameters
    ----------
    message : str
        The error's text.
    **info
        ``name`` (the dotted path), ``value`` and ``reason``, also attributes.
    """


def invalid(name: str, value: str | None, reason: str) -> InvalidParameterError:
    """The one way Python builds a parameter error, worded as the core's:
    ``invalid parameter `name` = value: reason`` (``invalid parameter
    `name`: reason`` where no one value is at fault, ``value`` None).
    ``name`` is the dotted path that :meth:`~flexquant.Scenario.set` and a
    TOML file accept."""
    shown = "" if value is None else f" = {value}"
    return InvalidParameterError(
        f"invalid parameter `{name}`{shown}: {reason}", name=name, value=value, reason=reason
    )


class ConfigFileError(FlexquantError, ValueError):
    """A configuration file is not a non-empty UTF-8 TOML document; ``.path``
    names the file, ``.reason`` says what is wrong.

    Parameters
    ----------
    message : str
        The error's text.
    **info
        ``path`` and ``reason``, also attributes.
    """


class UnstableStepError(FlexquantError, ValueError):
    """The explicit scheme was given ``dt`` at or above ``dt_max``.

    Parameters
    ----------
    message : str
        The error's text.
    **info
        ``name``, ``dt`` and ``dt_max``, also attributes.
    """


class OutputTooLargeError(FlexquantError, ValueError):
    """The recorded output would exceed ``bytes_limit``; ``bytes_needed`` says by how much.

    Parameters
    ----------
    message : str
        The error's text.
    **info
        ``bytes_needed`` and ``bytes_limit``, also attributes.
    """


class OutOfMemoryError(OutputTooLargeError, MemoryError):
    """The recorded output is within ``bytes_limit`` but ``bytes_needed`` could
    not be allocated; ``.what`` says which buffer. Refused before running.

    Parameters
    ----------
    message : str
        The error's text.
    **info
        ``what``, ``bytes_needed`` and ``bytes_limit``, also attributes.
    """


class DivergedError(FlexquantError, ArithmeticError):
    """The state went non-finite or beyond the divergence guard at time ``.t``.

    Parameters
    ----------
    message : str
        The error's text.
    **info
        ``t`` and ``step``, also attributes. A run that diverged also sets
        ``partial``, what it had recorded until then.
    """


class ControllerError(FlexquantError, RuntimeError):
    """A controller failed at time ``.t``.

    Parameters
    ----------
    message : str
        The error's text.
    **info
        ``t``, also an attribute.
    """


class CancelledError(FlexquantError):
    """A run was stopped by its cancel hook at time ``.t``.

    Parameters
    ----------
    message : str
        The error's text.
    **info
        ``t``, also an attribute.
    """


__all__ = [
    "CancelledError",
    "ConfigFileError",
    "ControllerError",
    "DivergedError",
    "FlexquantError",
    "InvalidParameterError",
    "OutOfMemoryError",
    "OutputTooLargeError",
    "UnstableStepError",
]
