"""What the companion notebooks share beyond the package: handing numbers and figures
to the book's text.

The book's chapters quote a notebook's numbers and show its figures through myst-nb's
glue, so a number in the prose is always the one the code printed. myst-nb is a tool of
the book, not of the package: where it is missing (Colab, a plain install), :func:`glue`
shows a figure as an ordinary output and keeps nothing for a text that is not there.
"""

from __future__ import annotations


def glue(name: str, value: object, display: bool = True) -> None:
    """Hand ``value`` to the book under ``name`` (myst-nb's ``glue``); without myst-nb,
    only display it if asked."""
    try:
        from myst_nb import glue as myst_glue
    except ImportError:
        if display:
            from IPython.display import display as show

            show(value)
        return
    myst_glue(name, value, display=display)
