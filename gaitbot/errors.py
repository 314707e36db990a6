"""The one exception family a user sees.

Every error a user can cause (a bad file, a bad argument, a missing servo) is raised as a
``GaitbotError`` whose message is one line naming the problem and the fix. The command-line
layer prints it without a traceback and exits non-zero.
"""


class GaitbotError(Exception):
    """A user-facing error: ``str(err)`` is one line saying what is wrong and how to fix it."""


class HardwareFault(GaitbotError):
    """A fault of the hardware, not of the user's input (a lost port, a servo fault): the command
    line prints the one-line message and exits 1 (``exit_code``) instead of 2."""

    exit_code = 1


try:  # termios.error (tcflush/tcsetattr on a vanished device) is not an OSError
    import termios as _termios

    #: Every exception type a serial port raises when the device behind it fails or vanishes:
    #: ``OSError`` (pyserial's ``SerialException`` included) and ``termios.error``.
    PORT_FAILURES: tuple[type[BaseException], ...] = (OSError, _termios.error)
except ImportError:  # pragma: no cover - Windows has no termios
    PORT_FAILURES = (OSError,)

#: The line every stop path prints when it could not confirm torque off on every servo.
TORQUE_UNKNOWN = "torque state unknown: TORQUE MAY STILL BE ON — cut servo power"


def describe_port_failure(exc: BaseException) -> str:
    """One line naming a port failure: ``termios.error: [Errno 5] Input/output error``."""
    args = getattr(exc, "args", ())
    if type(exc).__module__ == "termios" and len(args) == 2:
        text = f"[Errno {args[0]}] {args[1]}"
    else:
        text = (str(exc).splitlines() or [""])[0]
    name = type(exc).__name__ if type(exc).__module__ in ("builtins", "gaitbot.servo.bus") else \
        f"{type(exc).__module__.split('.')[0]}.{type(exc).__name__}"
    return f"{name}: {text}" if text else name
