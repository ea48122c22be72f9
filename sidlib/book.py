"""Regenerate the book: execute every notebook with papermill, collect artefacts.

Each notebook in ``book/`` has a cell tagged ``parameters`` with an
``output_dir`` entry; :func:`run_book` sets it, so that the notebook writes its
tables and figures there under stable names through :func:`save_table` and
:func:`save_figure`, which record each artefact with its paper number and
caption in the artefact folder's ``manifest.json``. :func:`run_book` then
renders every executed notebook as HTML and writes ``index.html``, a page that
shows every table and figure with its caption, so the whole book can be read
without Jupyter. The notebooks in ``book/`` themselves are never overwritten,
and an output folder is only ever cleaned of files an earlier run wrote
(listed in its ``.sidlib-book.json``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import html
import json
import logging
import multiprocessing
import os
import pathlib
import re
import sys
import tempfile
import time

import pandas as pd

from .exceptions import SidlibError

__all__ = ["book_dir", "notebooks", "notebook_parameters", "run_book", "save_table",
           "save_figure", "SavedFigure", "read_manifest", "write_index", "BookRun", "NotebookRun",
           "MANIFEST", "RUN_MANIFEST", "NOTEBOOK_ENV", "FIGURE_DPI"]

MANIFEST = "manifest.json"
"""File, in the artefact folder, listing each saved table and figure with its caption."""

NOTEBOOK_ENV = "SIDLIB_BOOK_NOTEBOOK"
"""Environment variable naming, in a kernel :func:`run_book` started, the notebook it runs."""

RUN_MANIFEST = ".sidlib-book.json"
"""File, in a ``book --out`` folder, listing every file the book runs wrote there."""

FIGURE_DPI = 200
"""Resolution of the PNG figures [dots per inch]."""

# Environment of the kernel subprocesses: silence the debugger's frozen-modules
# warning and jupyter_core's platformdirs deprecation warning.
_KERNEL_ENV = {"PYDEVD_DISABLE_FILE_VALIDATION": "1", "JUPYTER_PLATFORM_DIRS": "1",
               # figures shown in the executed notebooks (and so in their HTML), also
               # when the caller runs with MPLBACKEND=Agg (as the Makefile does)
               "MPLBACKEND": "module://matplotlib_inline.backend_inline"}


def book_dir():
    """The ``book/`` folder of the repository.

    Returns
    -------
    pathlib.Path
    """
    return pathlib.Path(__file__).resolve().parents[1] / "book"


def notebooks(only=None, folder=None):
    """The book's notebooks in chapter order.

    Parameters
    ----------
    only : sequence of str, optional
        Keep notebooks whose stem starts with one of these.
    folder : str or path-like, optional
        Folder of numbered notebooks (default: :func:`book_dir`).

    Returns
    -------
    list of pathlib.Path
    """
    folder = pathlib.Path(folder) if folder is not None else book_dir()
    if not folder.is_dir():
        raise SidlibError(f"{folder}: no such notebook folder")
    nbs = sorted(folder.glob("[0-9][0-9]*.ipynb"))
    if only:
        nbs = [nb for nb in nbs if any(nb.stem.startswith(o) or nb.stem == o for o in only)]
        if not nbs:
            raise SidlibError(f"no notebook matches {' '.join(only)}")
    if not nbs:
        raise SidlibError(f"{folder}: no numbered notebook (NN_name.ipynb)")
    return nbs


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages = []

    def emit(self, record):
        self.messages.append(record.getMessage())


def notebook_parameters(path):
    """The parameters a notebook declares, as papermill reads them.

    Parameters
    ----------
    path : str or path-like
        The notebook.

    Returns
    -------
    dict
        ``{name: {"name", "inferred_type_name", "default", "help"}}`` as
        :func:`papermill.inspect_notebook` gives it.

    Raises
    ------
    SidlibError
        If papermill cannot parse a line of the parameters cell (it would
        otherwise only log a warning and drop the parameter).
    """
    import papermill  # heavy (Jupyter stack): loaded only to run notebooks

    handler = _Collect()
    log = logging.getLogger("papermill")
    log.addHandler(handler)
    propagate, log.propagate = log.propagate, False
    try:
        params = papermill.inspect_notebook(str(path))
    finally:
        log.removeHandler(handler)
        log.propagate = propagate
    if handler.messages:
        raise SidlibError(f"{pathlib.Path(path).name}: parameters cell: {handler.messages[0]}")
    return params


# -- artefacts ----------------------------------------------------------------

def _paper_number(name):
    """'Table 2' for ``table_2_pitch``, 'Fig. 6' for ``fig_06_fourier``, else None."""
    m = re.match(r"(table|fig)_0*(\d+)(?:_|$)", name)
    if not m:
        return None
    return ("Table " if m.group(1) == "table" else "Fig. ") + m.group(2)


def read_manifest(folder, *, path=None):
    """The artefacts recorded in a folder's ``manifest.json``.

    Parameters
    ----------
    folder : str or path-like
        An artefact folder (``output_dir`` of the notebooks).
    path : path-like, optional
        Read this manifest file instead of ``folder/manifest.json``.

    Returns
    -------
    list of dict
        One entry per artefact, in the order first saved: ``name``, ``kind``
        (``table`` or ``figure``), ``number`` (e.g. ``"Table 2"``, or None for
        a chapter-only artefact), ``caption``, ``files`` and, once
        :func:`run_book` has seen it, ``notebook``.
    """
    path = pathlib.Path(path) if path is not None else pathlib.Path(folder) / MANIFEST
    if not path.is_file():
        return []
    try:
        entries = json.loads(path.read_text())["artefacts"]
    except (ValueError, KeyError, TypeError) as exc:
        raise SidlibError(f"{path}: not an artefact manifest ({exc})") from None
    return list(entries)


def _write_json_atomic(path, obj):
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1, ensure_ascii=False) + "\n")
    os.replace(tmp, path)


def _fragment(folder, notebook):
    """The manifest fragment a notebook writes while :func:`run_book` runs it."""
    return pathlib.Path(folder) / f".{MANIFEST}.{notebook}"


def _record(out, name, kind, files, caption, number):
    # Under run_book each kernel knows its notebook (NOTEBOOK_ENV) and writes
    # only its own fragment, so that notebooks can run at the same time
    # without racing on one file; run_book merges the fragments in chapter order.
    notebook = os.environ.get(NOTEBOOK_ENV)
    path = _fragment(out, notebook) if notebook else out / MANIFEST
    entries = {e["name"]: e for e in read_manifest(out, path=path)}
    old = entries.get(name, {})
    entries[name] = {"name": name, "kind": kind,
                     "number": number if number is not None else _paper_number(name),
                     "caption": caption, "files": [p.name for p in files],
                     **({"notebook": notebook} if notebook else
                        {"notebook": old["notebook"]} if "notebook" in old else {})}
    _write_json_atomic(path, {"artefacts": list(entries.values())})


def _check_name(name):
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise SidlibError(f"artefact name {name!r}: use letters, digits, '_', '-' and '.' only")


def save_table(table, name, output_dir, *, caption=None, number=None, float_format="%.4g"):
    """Write a table as CSV, Markdown and LaTeX into ``output_dir``.

    Parameters
    ----------
    table : pandas.DataFrame or pandas.Series
        The table, e.g. ``result.summary()``.
    name : str
        Stable file stem, e.g. ``"table_2_pitch"``: files ``name.csv``,
        ``name.md`` and ``name.tex``.
    output_dir : str or path-like
        Folder to write into; ``""`` or None writes nothing (the notebooks'
        default), so a notebook runs without side effects.
    caption : str, optional
        What the table shows, for the book's index.
    number : str, optional
        The paper's number, e.g. ``"Table 2"``; default: read from a name
        ``table_N_...``, else none (a chapter-only table).
    float_format : str
        Number format of the Markdown and LaTeX tables (the CSV keeps full
        precision).

    Returns
    -------
    None
        (so that a notebook cell ending with this call prints nothing)

    Examples
    --------
    >>> import pandas as pd, tempfile, pathlib
    >>> d = tempfile.mkdtemp()
    >>> save_table(pd.DataFrame({"x": [1.23456]}), "table_9_demo", d, caption="A demo")
    >>> sorted(p.name for p in pathlib.Path(d).iterdir())
    ['manifest.json', 'table_9_demo.csv', 'table_9_demo.md', 'table_9_demo.tex']
    >>> read_manifest(d)[0]["number"]
    'Table 9'
    """
    if not output_dir:
        return None

    _check_name(name)
    out = pathlib.Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    frame = table.to_frame() if isinstance(table, pd.Series) else table
    files = [out / f"{name}.{ext}" for ext in ("csv", "md", "tex")]
    frame.to_csv(files[0])
    # tabulate (through DataFrame.to_markdown) formats the Markdown table
    files[1].write_text(frame.to_markdown(floatfmt=float_format.lstrip("%")) + "\n")
    frame.to_latex(files[2], float_format=float_format, caption=caption)
    _record(out, name, "table", files, caption, number)
    return None


def save_figure(fig, name, output_dir, *, caption=None, number=None, formats=("png", "svg"),
                dpi=FIGURE_DPI, close=True):
    """Write a figure as PNG and SVG into ``output_dir``.

    A notebook cell that ends with this call shows the figure from the PNG
    just written: with ``close=True`` the figure is closed, so Jupyter does
    not draw it a second time (a multi-panel figure costs a second or more
    per drawing, the largest part of the book's run time).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    name : str
        Stable file stem, e.g. ``"fig_06_fourier"``.
    output_dir : str or path-like
        Folder to write into; ``""`` or None writes nothing and leaves the
        figure open (Jupyter then shows it as usual).
    caption : str, optional
        What the figure shows, for the book's index.
    number : str, optional
        The paper's number, e.g. ``"Fig. 11"``; default: read from a name
        ``fig_NN_...``, else none (a chapter-only figure).
    formats : sequence of str
        File formats (``png``, ``svg``, ``pdf``); the first is the one the
        index shows.
    dpi : float
        Resolution of raster formats [dots per inch].
    close : bool
        Close the figure once written (default).

    Returns
    -------
    SavedFigure or None
        The files written, displayed in Jupyter as the PNG (None when
        nothing was written).
    """
    if not output_dir:
        return None
    _check_name(name)
    out = pathlib.Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / f"{name}.{fmt}" for fmt in formats]
    import matplotlib.pyplot as plt  # heavy (matplotlib): only when a figure is saved

    tight = _tight_box(fig, dpi)
    if tight is None:
        # the general path: savefig lays the figure out for the first format,
        # and the other formats reuse the box it settled
        fig.savefig(files[0], bbox_inches="tight", dpi=dpi)
        tight = fig.get_tightbbox(fig.canvas.get_renderer()).padded(plt.rcParams["savefig.pad_inches"])
        rest = files[1:]
    else:
        rest = files
    with _no_placeholder_layout(fig):
        for path in rest:
            fig.savefig(path, bbox_inches=tight, dpi=dpi)
    _record(out, name, "figure", files, caption, number)
    if close:

        plt.close(fig)
    return SavedFigure(files=files, dpi=dpi, display_dpi=fig.get_dpi())


def _tight_box(fig, dpi):
    """The box ``fig.savefig(..., bbox_inches="tight", dpi=dpi)`` crops to, or None.

    The figure's tight box measured with an Agg renderer at ``dpi``, padded by
    ``savefig.pad_inches``, as matplotlib's ``print_figure`` measures it for
    ``bbox_inches="tight"``, so that every format of :func:`save_figure` is
    saved with this one box.  ``savefig`` would lay a figure out three times
    for a tight PNG (a draw without rendering, the box, the draw), and twice
    more for the SVG (its box again, and a draw without rendering for the inert
    layout engine ``tight_layout`` leaves); each pass over a multi-panel figure
    costs about as much as drawing it.  ``print_figure`` draws before it
    measures for the layout engines, which lay a figure out at draw time, and
    for the draw event's callbacks; without either, the tight box computes
    every position it needs itself (ticks, axis labels, titles, legends), so
    the draw is skipped here (the PNG is the same bytes: tests/test_book_figures.py,
    and every figure of the book).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    dpi : float
        Resolution of the raster format [dots per inch].

    Returns
    -------
    matplotlib.transforms.Bbox or None
        The padded box [in]; None (use the general path) when the figure has
        an active layout engine (it lays the figure out at every draw), an
        axes locator (savefig then needs the renderer of its own draw), a
        callback on its draw event, or a canvas without an Agg renderer.
    """
    import matplotlib  # loaded already: the figure exists
    import matplotlib.layout_engine  # loaded already: the figure exists

    engine = fig.get_layout_engine()
    if ((engine is not None
             and not isinstance(engine, matplotlib.layout_engine.PlaceHolderLayoutEngine))
            or any(ax.get_axes_locator() is not None for ax in fig.axes)
            or fig.canvas.callbacks.callbacks.get("draw_event")
            or not hasattr(fig.canvas, "get_renderer")):
        return None
    old = fig.dpi
    try:
        fig.dpi = dpi
        box = fig.get_tightbbox(fig.canvas.get_renderer())
    finally:
        fig.dpi = old
    return box.padded(matplotlib.rcParams["savefig.pad_inches"])


@contextlib.contextmanager
def _no_placeholder_layout(fig):
    """Drop, while saving with a given box, the inert layout engine ``tight_layout`` leaves.

    ``Figure.tight_layout`` leaves a ``PlaceHolderLayoutEngine`` (which does
    nothing), and ``savefig`` draws a figure that has any layout engine once
    more before saving; with the box given that draw is wasted.
    """
    from matplotlib.layout_engine import PlaceHolderLayoutEngine  # loaded already: the figure exists

    engine = fig.get_layout_engine()
    if not isinstance(engine, PlaceHolderLayoutEngine):
        yield
        return
    fig.set_layout_engine(None)
    try:
        yield
    finally:
        fig.set_layout_engine(engine)


@dataclasses.dataclass
class SavedFigure:
    """The files :func:`save_figure` wrote; Jupyter shows the PNG among them.

    Parameters
    ----------
    files : list of pathlib.Path
        The files written, in the order of ``formats``.
    dpi : float
        Resolution of the PNG [dots per inch].
    display_dpi : float
        Resolution the figure is shown at [dots per inch]: the PNG is
        displayed at its size in inches times this.
    """

    files: list
    dpi: float
    display_dpi: float

    def _repr_png_(self):
        png = next((p for p in self.files if p.suffix == ".png"), None)
        if png is None:
            return None
        data = png.read_bytes()
        # the PNG header (IHDR) holds the size in pixels, big-endian, at bytes 16-24
        w, h = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
        scale = self.display_dpi / self.dpi
        return data, {"width": round(w * scale), "height": round(h * scale)}

    def __repr__(self):
        return "SavedFigure(" + ", ".join(p.name for p in self.files) + ")"


# -- the index page -----------------------------------------------------------

def _chapter_title(path):
    """The first Markdown heading of a notebook, else its stem."""
    import nbformat  # Jupyter stack: loaded only to read notebooks

    try:
        nb = nbformat.read(str(path), as_version=4)
    except Exception:  # an unreadable notebook still gets an index entry
        return path.stem
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            for line in cell.source.splitlines():
                if line.startswith("#"):
                    return line.lstrip("#").strip()
    return path.stem


def _table_html(path):

    frame = pd.read_csv(path, index_col=0)
    return frame.to_html(float_format=lambda x: f"{x:.4g}", na_rep="", border=0,
                         classes="table")


_CSS = """body{font-family:sans-serif;max-width:70em;margin:auto;padding:1em;line-height:1.4}
figure{margin:1.5em 0;border-top:1px solid #ccc;padding-top:.5em}
img{max-width:100%}table.table{border-collapse:collapse;font-size:90%}
.table td,.table th{padding:2px 8px;border-bottom:1px solid #ddd;text-align:right}
.files{font-size:85%;color:#555}.failed{color:#b00}"""


def write_index(out, chapters, *, title="sidlib book", parameters=None):
    """Write ``out/index.html``: every table and figure with number and caption.

    Parameters
    ----------
    out : str or path-like
        The book output folder, with ``artefacts/`` (and its manifest).
    chapters : sequence of NotebookRun
        The chapters to link, in order.
    title : str
        Page title.
    parameters : dict, optional
        Parameters set for this run (``sidlib book -p``), shown under the title:
        the tables and figures are then not the book's defaults.

    Returns
    -------
    pathlib.Path
        The index page.
    """
    out = pathlib.Path(out)
    art = out / "artefacts"
    entries = read_manifest(art)
    esc = html.escape

    def anchor(e):
        return "a-" + e["name"]

    def label(e):
        return f"{e['number']}. " if e.get("number") else ""

    paper = [e for e in entries if e.get("number")]
    paper.sort(key=lambda e: (not e["number"].startswith("Table"),
                              int(re.sub(r"\D", "", e["number"]) or 0), e["name"]))
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(title)}</title>"
             f"<style>{_CSS}</style></head><body><h1>{esc(title)}</h1>",
             "<p>Regenerated by <code>sidlib book</code>. Each chapter links to its executed "
             "notebook rendered as HTML; every table and figure follows with its caption "
             "and files.</p>"]
    if parameters:
        parts.append("<p class='params'>Run with parameters set: " + ", ".join(
            f"<code>{esc(k)} = {esc(json.dumps(v))}</code>" for k, v in parameters.items())
            + " (<code>sidlib book -p</code>); the other values are the notebooks' own.</p>")
    parts.append("<h2>The paper's tables and figures</h2><ul>")
    parts += [f"<li><a href='#{anchor(e)}'>{esc(e['number'])}</a>: "
              f"{esc(e.get('caption') or e['name'])}</li>" for e in paper]
    parts.append("</ul><h2>Chapters</h2><ol>")
    for ch in chapters:
        status = f" <span class='failed'>failed: {esc(ch.error)}</span>" if ch.error else ""
        parts.append(f"<li><a href='#ch-{esc(ch.name)}'>{esc(ch.title)}</a>{status}</li>")
    parts.append("</ol>")
    named = {ch.name for ch in chapters}
    groups = [(ch.name, ch) for ch in chapters]
    if any(e.get("notebook") not in named for e in entries):
        groups.append((None, None))  # artefacts of notebooks not in this list
    for key, ch in groups:
        mine = [e for e in entries
                if (e.get("notebook") == key if key else e.get("notebook") not in named)]
        if ch is not None:
            links = [f"<a href='{esc(ch.link(out, 'html'))}'>read the chapter</a>"
                     if ch.html else "", f"<a href='{esc(ch.link(out, 'ipynb'))}'>notebook</a>"
                     if ch.notebook else ""]
            parts.append(f"<h2 id='ch-{esc(ch.name)}'>{esc(ch.title)}</h2><p>"
                         + " · ".join(x for x in links if x) + "</p>")
        else:
            parts.append("<h2>Other artefacts</h2>")
        for e in mine:
            files = [f for f in e["files"] if (art / f).is_file()]
            if not files:
                continue
            if e["kind"] == "figure":
                body = f"<img src='artefacts/{esc(files[0])}' alt='{esc(e['name'])}'>"
            else:
                csv = next((f for f in files if f.endswith(".csv")), None)
                body = _table_html(art / csv) if csv else ""
            caption = esc(e.get("caption") or "")
            flist = " ".join(f"<a href='artefacts/{esc(f)}'>{esc(f)}</a>" for f in files)
            parts.append(f"<figure id='{anchor(e)}'><figcaption><b>{esc(label(e))}</b>"
                         f"{caption} <span class='files'>[{flist}]</span></figcaption>"
                         f"{body}</figure>")
    parts.append("</body></html>\n")
    path = out / "index.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path


# -- running the book ---------------------------------------------------------

@dataclasses.dataclass
class NotebookRun:
    """One executed chapter.

    Parameters
    ----------
    name : str
        Notebook file name, e.g. ``"04_estimation.ipynb"``.
    title : str
        The chapter's first heading.
    notebook : pathlib.Path or None
        The executed notebook (None if papermill wrote none).
    html : pathlib.Path or None
        The notebook rendered as HTML.
    seconds : float
        Execution time [s].
    html_seconds : float
        HTML rendering time [s].
    error : str or None
        Why it failed: the cell's execution count, the first line of its
        source and the exception, or None.
    """

    name: str
    title: str
    notebook: pathlib.Path | None = None
    html: pathlib.Path | None = None
    seconds: float = 0.0
    html_seconds: float = 0.0
    error: str | None = None

    def link(self, out, kind):
        """Path of the executed notebook (``kind="ipynb"``) or its HTML, relative to ``out``.

        Parameters
        ----------
        out : path-like
            The book output folder.
        kind : str
            ``"ipynb"`` or ``"html"``.

        Returns
        -------
        str
        """
        p = self.html if kind == "html" else self.notebook
        return pathlib.Path(p).relative_to(out).as_posix()


@dataclasses.dataclass
class BookRun:
    """What :func:`run_book` did.

    Parameters
    ----------
    out : pathlib.Path
        The output folder.
    index : pathlib.Path
        ``out/index.html``.
    chapters : list of NotebookRun
        One per notebook run, in order.
    """

    out: pathlib.Path
    index: pathlib.Path
    chapters: list

    @property
    def failed(self):
        """The chapters that failed."""
        return [c for c in self.chapters if c.error]

    def summary(self):
        """A table of the time per notebook [s], as text.

        Returns
        -------
        str
        """
        w = max(len(c.name) for c in self.chapters)
        lines = [f"{'notebook':<{w}}  run [s]  html [s]  status"]
        for c in self.chapters:
            lines.append(f"{c.name:<{w}}  {c.seconds:7.1f}  {c.html_seconds:8.1f}  "
                         + ("FAILED" if c.error else "ok"))
        total = sum(c.seconds + c.html_seconds for c in self.chapters)
        lines.append(f"{'total':<{w}}  {total:7.1f} s; index: {self.index}")
        return "\n".join(lines)


_TYPES = {"int": (int,), "float": (int, float), "bool": (bool,), "str": (str,),
          "list": (list,), "dict": (dict,)}


def _notebook_params(nbs, parameters, fixed):
    """Per notebook, the parameters to inject; unknown names are an error."""
    declared = {nb: notebook_parameters(nb) for nb in nbs}
    for name in parameters:
        if name in ("output_dir",):
            raise SidlibError(f"parameter {name!r} is set by --out")
        if not any(name in d for d in declared.values()):
            known = sorted({k for d in declared.values() for k in d} - {"output_dir"})
            raise SidlibError(f"parameter {name!r} is declared by no notebook "
                              f"({', '.join(nb.name for nb in nbs)}); they declare: "
                              f"{', '.join(known) or 'none'}")
    result = {}
    for nb, decl in declared.items():
        params = {k: v for k, v in fixed.items() if k in decl}
        for name, value in parameters.items():
            if name not in decl:
                continue
            kind = decl[name]["inferred_type_name"]
            ok = _TYPES.get(kind)
            bad = ok is not None and (not isinstance(value, ok) or (
                isinstance(value, bool) and kind in ("int", "float")))
            if bad:
                raise SidlibError(f"parameter {name!r} of {nb.name} is {kind}, "
                                  f"got {json.dumps(value)}")
            params[name] = float(value) if kind == "float" else value
        result[nb] = params
    return result


def _load_run_manifest(out):
    marker = out / RUN_MANIFEST
    try:
        files = json.loads(marker.read_text())["files"]
        return {str(f) for f in files}
    except (ValueError, KeyError, TypeError, OSError) as exc:
        raise SidlibError(f"{marker}: unreadable book manifest ({exc}); "
                          "remove the folder yourself or choose another --out") from None


def _prepare_out(out, clean):
    """Make ``out`` ours: refuse a foreign non-empty folder; remove only our old files."""
    if out.exists() and not out.is_dir():
        raise SidlibError(f"{out}: exists and is not a folder")
    ours = set()
    if out.is_dir():
        if (out / RUN_MANIFEST).is_file():
            ours = _load_run_manifest(out)
        elif any(out.iterdir()):
            raise SidlibError(f"{out}: folder is not empty and was not written by 'sidlib book'"
                              " (no " + RUN_MANIFEST + "); choose a new or empty folder")
    for sub in ("notebooks", "artefacts"):
        if (out / sub).exists():
            for p in sorted((out / sub).rglob("*")):
                if p.is_file() and p.relative_to(out).as_posix() not in ours:
                    raise SidlibError(f"{p}: not written by 'sidlib book'; "
                                      f"move it out of {out / sub} first")
    if (out / "index.html").exists() and "index.html" not in ours:
        raise SidlibError(f"{out / 'index.html'}: not written by 'sidlib book'")
    if clean:  # only now, so that a refused run removes nothing
        for rel in sorted(ours):
            p = out / rel
            safe = not pathlib.PurePath(rel).is_absolute() and ".." not in pathlib.PurePath(rel).parts
            if safe and (p.is_file() or p.is_symlink()):
                p.unlink()
        ours = set()
    for sub in ("notebooks", "artefacts"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    _save_run_manifest(out, ours)
    return ours


def _save_run_manifest(out, ours, seconds=None, parameters=None):
    for sub in ("notebooks", "artefacts"):
        ours |= {p.relative_to(out).as_posix() for p in (out / sub).rglob("*") if p.is_file()}
    if (out / "index.html").is_file():
        ours.add("index.html")
    record = {"written_by": "sidlib book", "files": sorted(ours)}
    times = {**_previous_seconds(out), **(seconds or {})}
    if times:
        record["seconds"] = times
    if parameters:
        record["parameters"] = parameters      # what -p (and --seed) set for the last run
    _write_json_atomic(out / RUN_MANIFEST, record)


def _previous_seconds(out):
    """Execution time [s] per notebook from the last run into ``out``, if any."""
    try:
        times = json.loads((out / RUN_MANIFEST).read_text()).get("seconds", {})
        return {str(k): float(v) for k, v in times.items()}
    except (ValueError, TypeError, AttributeError, OSError):
        return {}


@contextlib.contextmanager
def _kernel_env():
    """Environment variables for the kernel subprocesses, restored afterwards."""
    old = {k: os.environ.get(k) for k in _KERNEL_ENV}
    os.environ.update(_KERNEL_ENV)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _ipc_kernel_manager(socket_dir):
    """A kernel manager class whose kernels talk over IPC sockets in ``socket_dir``.

    No TCP ports, and no "Kernel is running over TCP without encryption"
    warning from the kernel. A class (not an instance) so that nbclient owns
    and shuts down each kernel itself.
    """
    from jupyter_client.manager import KernelManager  # Jupyter stack: only to run notebooks

    class IPCKernelManager(KernelManager):
        def __init__(self, **kwargs):
            kwargs.setdefault("transport", "ipc")
            kwargs.setdefault("ip", os.path.join(socket_dir, "kernel"))
            super().__init__(**kwargs)

    return IPCKernelManager


def _execute(nb, target, params, cwd):
    """Run one notebook; return None or why it failed, in one line."""
    import papermill  # heavy (Jupyter stack): loaded only to run notebooks

    with tempfile.TemporaryDirectory(prefix="sidlib-kernel-") as tmp:
        try:
            papermill.execute_notebook(str(nb), str(target), parameters=params,
                                       kernel_name="python3", progress_bar=False,
                                       # written once at the end (and on failure), not after
                                       # every cell: a chapter with a dozen figures is re-encoded
                                       # and re-validated a dozen times otherwise
                                       request_save_on_cell_execute=False,
                                       cwd=str(cwd), kernel_manager_class=_ipc_kernel_manager(tmp),
                                       # jupyter_client interrupts every kernel it shuts down; on a
                                       # busy machine the kernel is still handling a message and
                                       # logs "KeyboardInterrupt caught in kernel" to the terminal.
                                       # A failing cell is reported through papermill instead.
                                       extra_arguments=["--IPKernelApp.log_level=CRITICAL"],
                                       # every cell has returned and every file is written: the
                                       # kernel is stopped at once instead of asked to exit and
                                       # waited for (~0.5 s a notebook, 10-20 s of the test suite)
                                       shutdown_kernel="immediate")
        except papermill.PapermillExecutionError as exc:
            first = next((line for line in exc.source.splitlines()
                          if line.strip() and not line.startswith("# NBVAL")), "")
            evalue = str(exc.evalue).splitlines()[0] if str(exc.evalue) else ""
            return f"cell [{exc.exec_count}] `{first.strip()}`: {exc.ename}: {evalue}"
        except Exception as exc:  # a dead kernel or timeout fails this chapter, not the book
            return f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
    return None


def _run_notebook(nb, target, params, cwd):
    """Execute one notebook in this process; return (error or None, seconds).

    Module level so that a process pool can run it; the kernel inherits
    ``NOTEBOOK_ENV`` and so writes its own manifest fragment.
    """
    t0 = time.perf_counter()
    old = os.environ.get(NOTEBOOK_ENV)
    os.environ[NOTEBOOK_ENV] = nb.name
    try:
        with _kernel_env():
            error = _execute(nb, target, params, cwd)
    finally:
        if old is None:
            os.environ.pop(NOTEBOOK_ENV, None)
        else:
            os.environ[NOTEBOOK_ENV] = old
    return error, time.perf_counter() - t0


def _run_notebook_task(task):
    """:func:`_run_notebook` for a pool: ``(index, error, seconds)``, never raising."""
    i, *args = task
    try:
        return (i, *_run_notebook(*args))
    except Exception as exc:  # a worker's failure fails this chapter, not the book
        return i, f"{type(exc).__name__}: {exc}", 0.0


def _default_jobs(n_notebooks):
    """Notebooks at once: one per core, at most one per notebook."""
    return max(1, min(n_notebooks, os.cpu_count() or 1))


def run_book(out="build", *, smoke=False, only=None, seed=None, parameters=None,
             notebook_dir=None, progress=None, jobs=None):
    """Execute the notebooks with papermill, render them and index the artefacts.

    A failing notebook does not stop the run: the others still run, its
    executed copy (up to the failing cell) is rendered, and the failure is
    in the returned :class:`BookRun` (``failed``).  Notebooks are independent
    (each reads the committed campaign, none another's output), so ``jobs``
    of them run at once, each in its own kernel; the longest (by the
    previous run's times) start first.  The artefact manifest and the index
    are in chapter order whatever the order the notebooks finish in.

    Parameters
    ----------
    out : str or path-like
        Output folder: executed notebooks and their HTML go to
        ``out/notebooks/``, tables and figures to ``out/artefacts/``, the
        index to ``out/index.html``. It must be new, empty or written by an
        earlier run (``out/.sidlib-book.json``); a run of the whole book
        first removes the files the earlier runs wrote, and nothing else; a
        run with ``only`` adds to them.
    smoke : bool
        Pass ``smoke=True`` (short records, small Monte Carlo counts).
    only : sequence of str, optional
        Notebook stems or prefixes to run (default: all).
    seed : int, optional
        Override every notebook's ``seed`` parameter.
    parameters : dict, optional
        ``{name: value}`` passed to every notebook that declares ``name``;
        a name no notebook declares is an error.
    notebook_dir : str or path-like, optional
        Folder of the notebooks (default: the repository's ``book/``).
    progress : bool, optional
        Show a progress bar on stderr (default: when stderr is a terminal).
    jobs : int, optional
        Notebooks executed at once (default: the number of cores, at most
        the number of notebooks); 1 runs them one after the other in this
        process.

    Returns
    -------
    BookRun

    Raises
    ------
    SidlibError
        For an unknown parameter, a parameters cell papermill cannot parse,
        a ``jobs`` below 1, or an output folder the book did not write;
        raised before anything is written or removed.
    """
    from tqdm.auto import tqdm  # optional display dependency: only for the progress bar

    out = pathlib.Path(out).resolve()
    nbs = notebooks(only, folder=notebook_dir)
    if jobs is None:
        jobs = _default_jobs(len(nbs))
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise SidlibError(f"jobs must be a whole number of at least 1, got {jobs!r}")
    fixed = {"output_dir": str(out / "artefacts"), "smoke": bool(smoke)}
    if seed is not None:
        fixed["seed"] = int(seed)
    per_nb = _notebook_params(nbs, dict(parameters or {}), fixed)
    previous = _previous_seconds(out)
    ours = _prepare_out(out, clean=only is None)
    nb_out, art = out / "notebooks", out / "artefacts"
    cwd = pathlib.Path(notebook_dir) if notebook_dir is not None else book_dir()
    chapter_order = [nb.name for nb in notebooks(folder=notebook_dir)]
    runs = {nb: NotebookRun(name=nb.name, title=_chapter_title(nb)) for nb in nbs}
    exporter = None
    bar = None

    def finish(nb, error, seconds):
        nonlocal exporter
        run, target = runs[nb], nb_out / nb.name
        run.error, run.seconds = error, seconds
        if target.is_file():
            run.notebook = target
            t0 = time.perf_counter()
            if exporter is None:
                from nbconvert import HTMLExporter  # one exporter, in this process
                exporter = HTMLExporter()
            body, _ = exporter.from_filename(str(target))
            run.html = target.with_suffix(".html")
            run.html.write_text(body, encoding="utf-8")
            run.html_seconds = time.perf_counter() - t0
        _merge_fragment(art, nb.name, chapter_order)
        _save_run_manifest(out, ours)
        bar.set_postfix_str(nb.stem)
        bar.update()

    def progress_bar():
        return tqdm(total=len(nbs), desc="book", unit="notebook", file=sys.stderr,
                    disable=(not progress) if progress is not None else None)

    # longest first (by the previous run), so that the last to finish is short
    queue = sorted(nbs, key=lambda nb: -previous.get(nb.name, float("inf")))
    if jobs == 1:
        bar = progress_bar()
        for nb in queue:
            finish(nb, *_run_notebook(nb, nb_out / nb.name, per_nb[nb], cwd))
    else:
        # Each worker runs one kernel at a time; the kernels are always fresh
        # processes. Spawned workers, on every platform: a worker forked from a
        # process that has already run kernels (a notebook, a test session)
        # inherits ZeroMQ and asyncio state and can hang.
        tasks = [(i, nb, nb_out / nb.name, per_nb[nb], cwd) for i, nb in enumerate(queue)]
        with multiprocessing.get_context("spawn").Pool(jobs) as pool:
            done = pool.imap_unordered(_run_notebook_task, tasks)
            bar = progress_bar()
            for i, error, seconds in done:
                finish(queue[i], error, seconds)
    bar.close()
    chapters = [runs[nb] for nb in nbs]
    given = {k: v for k, v in dict(parameters or {}).items()}
    if seed is not None:
        given["seed"] = int(seed)
    index = write_index(out, chapters, parameters=given)
    _save_run_manifest(out, ours, seconds={c.name: round(c.seconds, 2) for c in chapters},
                       parameters=given)
    return BookRun(out=out, index=index, chapters=chapters)


def _merge_fragment(art, name, chapter_order):
    """Move a notebook's manifest fragment into the manifest, in chapter order."""
    frag = _fragment(art, name)
    if not frag.is_file():
        return
    mine = read_manifest(art, path=frag)
    names = {e["name"] for e in mine}
    entries = [e for e in read_manifest(art)
               if e["name"] not in names and e.get("notebook") != name] + mine
    rank = {nb: i for i, nb in enumerate(chapter_order)}
    entries.sort(key=lambda e: rank.get(e.get("notebook"), len(rank)))  # stable: save order kept
    _write_json_atomic(art / MANIFEST, {"artefacts": entries})
    frag.unlink()
