"""The exceptions of fluxcal: one base class and three kinds of refusal.

The message is the first line the ``fluxcal`` command prints for the same cause (without its
``error:``); ``hint`` says what to change, in this package's keyword arguments, when one change
does; ``details`` holds the numbers behind a refusal (what ``fluxcal --verbose`` adds).
"""

from __future__ import annotations


class FluxcalError(Exception):
    """Any refusal of fluxcal's: the message is the CLI's first line."""

    hint: str | None = None
    """What to change, in this package's words (a keyword argument), or None."""

    details: list[str] = []
    """The numbers behind the refusal (eigenvalues, condition numbers, costs)."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.hint = None
        self.details = []


class InputError(FluxcalError, ValueError):
    """Bad input: a file that cannot be read or used, an option out of range, a missing probe."""


class UnderdeterminedError(FluxcalError):
    """Data that cannot determine the parameters (too few samples, attitudes in one direction or
    on too few cones, too few plateaus); ``hint`` names a model or mode they do determine."""


class FaultError(FluxcalError):
    """A fault found and refused: wiring (an axis swapped or inverted), the clock offset, the
    units, probes that disagree, or a fit no real sensor of the profile can have."""
