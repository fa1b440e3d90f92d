"""The exceptions of platvib.

Every error platvib raises on purpose derives from :class:`PlatvibError`; each
subclass also derives from the built-in exception it means, so that callers who
do not know platvib can still catch ``ValueError`` or ``FileNotFoundError``.
The command line turns a :class:`PlatvibError` into one line on stderr and exit
status 2.

Every warning platvib issues derives from :class:`PlatvibWarning` (a ``UserWarning``), so
``warnings.simplefilter("error", PlatvibWarning)`` turns platvib's warnings, and only those,
into errors; a deprecated name warns with :class:`PlatvibDeprecationWarning`.
"""

from __future__ import annotations

__all__ = [
    "ArgumentError",
    "ConfigurationError",
    "DataError",
    "EstimationError",
    "HoldRejectedError",
    "IllConditionedError",
    "MissingExtraError",
    "ModelNotFoundError",
    "OutputError",
    "PlatvibDeprecationWarning",
    "PlatvibError",
    "PlatvibWarning",
    "SpecError",
    "UnstableError",
]


class PlatvibError(Exception):
    """Base class of every error platvib raises on purpose.

    Args:
        message: What is wrong, in words a user can act on.
        file: The file the problem is in, if any.
        field: The field of that file (e.g. ``links[3].inertia``), if any.
    """

    def __init__(self, message: str, *, file: str | None = None, field: str | None = None):
        self.message = message
        self.file = file
        self.field = field
        super().__init__(self.__str__())

    def __str__(self) -> str:
        from platvib.textsafe import terminal

        parts = [p for p in (self.file, self.field) if p]
        parts.append(self.message)
        # a name from the user's files (a CSV header, a configuration) is shown, never run
        return terminal(": ".join(parts))


class SpecError(PlatvibError, ValueError):
    """A model file (or a parameter built in Python) is invalid."""


class ModelNotFoundError(PlatvibError, FileNotFoundError):
    """A model name is neither a built-in model nor an existing file."""


class ConfigurationError(PlatvibError, ValueError):
    """An arm configuration (``--config`` / ``--q``) is invalid for the model."""


class OutputError(PlatvibError, KeyError):
    """An output name that the model does not have."""

    def __str__(self) -> str:  # KeyError would repr() the message
        return PlatvibError.__str__(self)


class UnstableError(PlatvibError, ArithmeticError):
    """The linearised model is not statically stable (stiffness not positive definite)."""


class IllConditionedError(PlatvibError, ArithmeticError):
    """The model's matrices span more than double precision resolves (the message names the
    ratio): no answer is better than a wrong one."""


class ArgumentError(PlatvibError, ValueError):
    """A command-line or API argument is out of its range."""


class DataError(PlatvibError, ValueError):
    """A data file (CSV of measurements, PSD, ...) is unusable."""


class MissingExtraError(PlatvibError, ImportError):
    """An optional dependency is not installed; the message names the extra that brings it
    (``pip install 'platvib[dask]'``). Also an ``ImportError``."""


def import_extra(module: str, extra: str, purpose: str):
    """Import an optional dependency, or say which extra of platvib installs it.

    Args:
        module: The module to import (``"distributed"``).
        extra: The extra of ``pyproject.toml`` that brings it (``"dask"``).
        purpose: What needs it, for the message (``"a sweep on a Dask scheduler"``).

    Returns:
        The module.

    Raises:
        MissingExtraError: the module is not installed.
    """
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        top = module.split(".")[0]
        raise MissingExtraError(
            f"{purpose} needs {top}, which is not installed: pip install 'platvib[{extra}]'"
        ) from None


class EstimationError(PlatvibError, RuntimeError):
    """An estimator cannot give trustworthy numbers (no excitation, divergence)."""


class HoldRejectedError(EstimationError):
    """The record refuses the intersample model (hold) the user forced, and fits another.

    Args:
        message: What is wrong, in words a user can act on.
        fits: The hold the record fits.
        file: The file the problem is in, if any.
    """

    def __init__(self, message: str, *, fits: str, file: str | None = None):
        super().__init__(message, file=file)
        self.fits = fits


class PlatvibWarning(UserWarning):
    """Base class of every warning platvib issues (suspicious data, implausible input)."""


class PlatvibDeprecationWarning(PlatvibWarning, DeprecationWarning):
    """A name platvib keeps for a while under another (the message names the new one)."""


def deprecated_alias(old: str, new: str) -> property:
    """A read-only property ``old`` that returns attribute ``new`` and warns that it moved.

    Args:
        old: The deprecated name.
        new: The name to use.
    """

    def getter(self):
        import warnings

        warnings.warn(
            f"{type(self).__name__}.{old} is deprecated: use .{new}",
            PlatvibDeprecationWarning,
            stacklevel=2,
        )
        return getattr(self, new)

    return property(getter, doc=f"Deprecated alias of :attr:`{new}`.")
