"""What acteach raises when it cannot do what it was asked: one base class, so that a
caller (the command line first) can tell these apart from a bug, and each message one
line that says what is wrong and, where it can, how to fix it."""


class ActeachError(Exception):
    """The base of acteach's own errors. The command line prints the message alone,
    without a traceback, and exits with status 2."""


class SpecError(ActeachError, ValueError):
    """A spec, a sweep, a study or a list of seeds that cannot be trained; the message
    names the field or value and what it must be."""


class UnknownExperimentError(ActeachError, KeyError):
    """A tag that names no experiment, variant or 2019 run; the message lists the valid
    ones."""

    def __str__(self) -> str:
        # KeyError shows its argument quoted, as a dictionary key; this is a sentence
        return str(self.args[0]) if self.args else ""
