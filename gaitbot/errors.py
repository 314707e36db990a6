"""The one exception family a user sees.

Every error a user can cause (a bad file, a bad argument, a missing servo) is raised as a
``GaitbotError`` whose message is one line naming the problem and the fix. The command-line
layer prints it without a traceback and exits non-zero.
"""


class GaitbotError(Exception):
    """A user-facing error: ``str(err)`` is one line saying what is wrong and how to fix it."""
