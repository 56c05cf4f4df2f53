"""HTML building blocks of the reports: one self-contained page, figures embedded."""

import base64
import html
import importlib.metadata
import math
from importlib import resources
from string import Template


def escape(value):
    """Text made safe for HTML."""
    return html.escape(str(value), quote=True)


def format_value(value):
    """A figure of merit as a table shows it (6 significant digits, NaN as 'n/a')."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def verdict(passed):
    """PASS / FAIL as a coloured span."""
    return (f'<span class="{"pass" if passed else "fail"}">'
            f'{"PASS" if passed else "FAIL"}</span>')


def table(headers, rows, table_id=None, numeric_columns=()):
    """An HTML table (no header row when ``headers`` is None); cells are escaped
    unless given as ``("html", markup)``."""
    def cell(value, column):
        klass = ' class="number"' if column in numeric_columns else ""
        if isinstance(value, tuple) and value[0] == "html":
            return f"<td{klass}>{value[1]}</td>"
        return f"<td{klass}>{escape(value)}</td>"
    head = ("<thead><tr>" + "".join(f"<th>{escape(h)}</th>" for h in headers)
            + "</tr></thead>\n") if headers else ""
    body = "\n".join("<tr>" + "".join(cell(v, i) for i, v in enumerate(row)) + "</tr>"
                     for row in rows)
    ident = f' id="{escape(table_id)}"' if table_id else ""
    return f"<table{ident}>\n{head}<tbody>\n{body}\n</tbody>\n</table>"


def png_base64(png):
    """PNG bytes as the base64 text of an inline ``data:image/png`` source."""
    return base64.b64encode(png).decode("ascii")


def figure(fig):
    """A :class:`wdpr_hil.report.run_figures.ReportFigure` as ``<figure>``, PNG inline."""
    data = png_base64(fig.png)
    return (f'<figure id="{escape(fig.slug)}" data-report-figure="{escape(fig.slug)}">\n'
            f'<h3>{escape(fig.title)}</h3>\n'
            f'<img alt="{escape(fig.title)}" src="data:image/png;base64,{data}">\n'
            f'<figcaption>{escape(fig.caption)}</figcaption>\n</figure>')


def section(title, *parts, section_id=None):
    """``<section>`` with an ``<h2>`` heading."""
    ident = f' id="{escape(section_id)}"' if section_id else ""
    return f"<section{ident}>\n<h2>{escape(title)}</h2>\n" + "\n".join(parts) + "\n</section>"


def details(summary, text):
    """A collapsed ``<details>`` block holding preformatted text."""
    return f"<details><summary>{escape(summary)}</summary><pre>{escape(text)}</pre></details>"


RUN_LOG_ORIGIN = ("from the run log alone (<code>wdpr-hil report RUN.mcap --out DIR</code> "
                  "makes the same page).")


def page(title, body, origin=RUN_LOG_ORIGIN):
    """The whole page, from the package's template; ``origin`` (HTML) says in the
    footer what the page was made from."""
    template = Template(resources.files("wdpr_hil.report").joinpath("templates/report.html")
                        .read_text(encoding="utf-8"))
    try:
        version = importlib.metadata.version("wdpr-hil")
    except importlib.metadata.PackageNotFoundError:
        version = "(not installed)"
    return template.substitute(title=escape(title), body=body, version=escape(version),
                               origin=origin)
