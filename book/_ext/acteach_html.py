"""HTML build details of the acteach book.

* Sphinx 7.4 registers an inline script (one with a body and no file) twice when an extension adds it after the
  builder has started: once under the file name ``None`` and once under ``""``, which compare as different. The
  second copy of sphinx-thebe's configuration script then re-declares a ``const`` and the browser reports an error
  on every page. This extension keeps the first copy of every script.
* ``book/_static/acteach.css`` is the book's own style sheet: code at a size at which a 90-character line fits
  the article column.
* The book cites in author-year style; the bibliography style ``acteach_author_year`` labels its entries the same
  way ("Sutton and Barto, 2018"), so that a citation and the entry it links to read alike.
"""

from __future__ import annotations

from pathlib import Path

from pybtex.plugin import register_plugin
from pybtex.richtext import Text
from pybtex.style.formatting.unsrt import Style as UnsrtStyle
from pybtex.style.labels import BaseLabelStyle


def _drop_duplicate_scripts(app, pagename, templatename, context, doctree) -> None:
    scripts = context.get("script_files")
    if not scripts:
        return
    seen = set()
    kept = []
    for script in scripts:
        attributes = getattr(script, "attributes", {}) or {}
        key = (getattr(script, "filename", script) or "", tuple(sorted(attributes.items())))
        if key not in seen:
            seen.add(key)
            kept.append(script)
    scripts[:] = kept


def _surname(person) -> str:
    return Text.from_latex(" ".join(person.prelast_names + person.last_names)).render_as("text")


class AuthorYearLabels(BaseLabelStyle):
    """Labels such as "Achiam, 2018", "Sutton and Barto, 2018" and "Mnih et al., 2016"."""

    def format_labels(self, sorted_entries):
        used: dict[str, int] = {}
        for entry in sorted_entries:
            persons = entry.persons.get("author") or entry.persons.get("editor") or []
            names = [_surname(person) for person in persons]
            if not names:
                authors = entry.fields.get("title", entry.key)
            elif len(names) == 1:
                authors = names[0]
            elif len(names) == 2 and names[1] != "others":
                authors = f"{names[0]} and {names[1]}"
            else:
                authors = f"{names[0]} et al."
            label = f"{authors}, {entry.fields.get('year', 'n.d.')}"
            used[label] = used.get(label, 0) + 1
            yield label if used[label] == 1 else f"{label}{chr(ord('a') + used[label] - 1)}"


class AuthorYearStyle(UnsrtStyle):
    """The ``unsrt`` entry format, sorted by author, year and title, with author-year labels."""

    default_label_style = "acteach_author_year"
    default_sorting_style = "author_year_title"


register_plugin("pybtex.style.labels", "acteach_author_year", AuthorYearLabels)
register_plugin("pybtex.style.formatting", "acteach_author_year", AuthorYearStyle)


def _add_static_folder(app, config) -> None:
    config.html_static_path.append(str(Path(__file__).resolve().parents[1] / "_static"))


def setup(app):
    app.connect("config-inited", _add_static_folder)
    app.add_css_file("acteach.css")
    app.connect("html-page-context", _drop_duplicate_scripts)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
