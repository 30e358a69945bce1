"""Errors that vicopt reports to users as one line (CLI exit status 2 or 1)."""

from __future__ import annotations

import reprlib


#: Longest representation of an offending value in a message [characters].
MAX_VALUE_REPR = 200


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 3, 8, 8, 6
_REPR.maxstring, _REPR.maxother = 160, 160


def short_repr(value: object, limit: int = MAX_VALUE_REPR) -> str:
    """``repr(value)`` of bounded length and cost (:mod:`reprlib`: nested containers are cut at a
    few levels and items, so an alias-expanded list of 10^9 items costs nothing to show)."""
    if type(value).__module__ == "numpy" and getattr(value, "ndim", None) == 0:
        value = value.item()  # type: ignore[attr-defined]  # 3.5, not np.float64(3.5)
    if isinstance(value, str):
        text = repr(value)
    else:
        text = _REPR.repr(value)
    if len(text) > limit:
        text = text[: limit - 30] + f"... [{len(text)} characters]"
    return text


class InputError(ValueError):
    """Bad user input: a malformed file, a non-physical parameter, NaN, a mismatch.

    The message names the field and the offending value; the CLI prints it on one line and
    exits with status 2 without writing any output file.
    """

    def __init__(self, field: str, value: object, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field}: {reason} (got {short_repr(value)})")


class SolveError(RuntimeError):
    """A computation that could not produce a valid result (infeasible, unconverged,
    a certificate that does not hold). The CLI prints it on one line and exits with status 1."""


class Terminated(BaseException):
    """SIGTERM or SIGHUP received: unwinds like KeyboardInterrupt, so staged outputs are removed."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


#: The first termination signal (SIGTERM, SIGHUP, SIGINT) this process received, or None.
#: Recorded by the CLI's handler besides raising, because a library that runs Python callbacks
#: (CasADi during IPOPT) can catch the raised exception and carry on; every output commit
#: (:mod:`vicopt.atomic`) and the CLI's exit path consult this record, so an interrupted
#: command never puts an output in place whatever happened to the exception.
_received_signal = None


def note_signal(signum: int) -> None:
    """Record ``signum`` as received (the first one recorded is kept)."""
    global _received_signal
    if _received_signal is None:
        _received_signal = int(signum)


def received_signal():
    """The recorded termination signal number, or None."""
    return _received_signal


def clear_signal() -> None:
    """Forget a recorded signal (the CLI does so at the start and end of each command)."""
    global _received_signal
    _received_signal = None


def raise_if_signalled() -> None:
    """Raise KeyboardInterrupt (SIGINT) or :class:`Terminated` when a signal was recorded."""
    sig = _received_signal
    if sig is None:
        return
    import signal

    if sig == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(sig)
