"""The book command (:func:`sidlib.book.run_book`): parameters, captions, index, failures, folder safety.

Tiny notebooks written by the tests (each costs a kernel), and chapter 00 for
the parameter page and the index; the chapters themselves are tested in
``test_book.py``.
"""

import json
import shutil

import nbformat
import pytest

import sidlib as sid
from sidlib.exceptions import SidlibError

papermill = pytest.importorskip("papermill")




def write_tiny_book(folder, *, fail=False):
    """Numbered notebooks that save one table each; ``fail`` adds one that raises."""
    folder.mkdir(parents=True, exist_ok=True)
    meta = {"kernelspec": {"name": "python3", "language": "python", "display_name": "Python 3"},
            "language_info": {"name": "python"}}
    params = nbformat.v4.new_code_cell(
        'output_dir: str = ""  # folder for tables; "" writes nothing\n'
        'name: str = "table_9_tiny"  # file stem of the table\n'
        'scale: float = 1.0  # factor applied to the table [-]',
        metadata={"tags": ["parameters"]})
    body = nbformat.v4.new_code_cell(
        "import pandas as pd\nimport sidlib as sid\n"
        'sid.book.save_table(pd.DataFrame({"x": [scale]}), name, output_dir,\n'
        '                    caption=f"A tiny table scaled by {scale}")')
    nbs = {"01_tiny.ipynb": [nbformat.v4.new_markdown_cell("# Tiny chapter"), params, body]}
    if fail:
        nbs["02_fails.ipynb"] = [nbformat.v4.new_markdown_cell("# Failing chapter"),
                                 nbformat.v4.new_code_cell(params.source, metadata=params.metadata),
                                 nbformat.v4.new_code_cell("x = 1"),
                                 nbformat.v4.new_code_cell("raise ValueError('boom')\nx = 2")]
    for fname, cells in nbs.items():
        nbformat.write(nbformat.v4.new_notebook(cells=cells, metadata=meta), folder / fname)
    return folder


def test_an_unparseable_parameters_line_is_an_error(tmp_path):
    book = write_tiny_book(tmp_path / "nb")
    nb = nbformat.read(book / "01_tiny.ipynb", as_version=4)
    nb.cells[1].source += "\nratio: float = 0.5  # model/full scale = 1/2"
    nbformat.write(nb, book / "01_tiny.ipynb")
    with pytest.raises(SidlibError, match="01_tiny.ipynb: parameters cell: Unable to parse"):
        sid.book.notebook_parameters(book / "01_tiny.ipynb")


def test_save_table_and_figure_write_every_format_and_record_number_and_caption(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd
    from PIL import Image

    assert sid.book.save_table(pd.DataFrame({"x": [1.0]}), "t", "", caption="c") is None
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    table = pd.DataFrame({"estimate": [1.23456, -2.5]}, index=["m_w", "m_q"])
    assert sid.book.save_table(table, "table_2_pitch", tmp_path, caption="Pitch <estimates>") is None
    assert sid.book.save_figure(fig, "nothing", "", caption="c") is None
    assert plt.fignum_exists(fig.number), "nothing written: the figure stays for Jupyter to show"
    kept = sid.book.save_figure(fig, "fig_11_residuals", tmp_path, caption="Residuals", close=False)
    assert plt.fignum_exists(fig.number)
    saved = sid.book.save_figure(fig, "ch04_fig_extra", tmp_path, caption="Extra", number="Fig. 99")
    assert not plt.fignum_exists(fig.number), "closed: Jupyter shows the PNG, not a second drawing"
    data, size = saved._repr_png_()
    assert data == (tmp_path / "ch04_fig_extra.png").read_bytes()
    px = Image.open(tmp_path / "ch04_fig_extra.png").size
    assert (size["width"], size["height"]) == (round(px[0] / 2), round(px[1] / 2)), \
        "shown at the figure's own size (100 dpi), not twice it"
    assert [f.name for f in kept.files] == ["fig_11_residuals.png", "fig_11_residuals.svg"]
    names = {p.name for p in tmp_path.iterdir()}
    assert {"table_2_pitch.csv", "table_2_pitch.md", "table_2_pitch.tex", "fig_11_residuals.png",
            "fig_11_residuals.svg", sid.book.MANIFEST} <= names
    assert "| m_w" in (tmp_path / "table_2_pitch.md").read_text()
    assert "1.235" in (tmp_path / "table_2_pitch.md").read_text()
    assert "\\caption{Pitch <estimates>}" in (tmp_path / "table_2_pitch.tex").read_text()
    assert min(Image.open(tmp_path / "fig_11_residuals.png").info["dpi"]) >= 199.5
    assert "<svg" in (tmp_path / "fig_11_residuals.svg").read_text()
    entries = {e["name"]: e for e in sid.book.read_manifest(tmp_path)}
    assert entries["table_2_pitch"]["number"] == "Table 2"
    assert entries["fig_11_residuals"]["number"] == "Fig. 11"
    assert entries["ch04_fig_extra"]["number"] == "Fig. 99"
    assert entries["fig_11_residuals"]["files"] == ["fig_11_residuals.png", "fig_11_residuals.svg"]
    # saving again under the same name replaces the entry, not duplicates it
    sid.book.save_table(table, "table_2_pitch", tmp_path, caption="Again")
    again = sid.book.read_manifest(tmp_path)
    assert [e["name"] for e in again].count("table_2_pitch") == 1
    assert again[0]["caption"] == "Again"


def test_book_chapter_gets_its_parameter_html_and_an_index_of_every_captioned_artefact(tmp_path):
    import html

    out = tmp_path / "build"
    book = sid.book.run_book(out, smoke=True, only=["00"], parameters={"tunnel_airspeed_mps": 25},
                             progress=False)
    assert not book.failed and [c.name for c in book.chapters] == ["00_scaling.ipynb"]
    executed = nbformat.read(out / "notebooks" / "00_scaling.ipynb", as_version=4)
    injected = [c for c in executed.cells if "injected-parameters" in c.metadata.get("tags", [])]
    assert "tunnel_airspeed_mps = 25.0" in injected[0].source
    assert "<html" in (out / "notebooks" / "00_scaling.html").read_text()[:2000].lower()
    index = (out / "index.html").read_text()
    entries = sid.book.read_manifest(out / "artefacts")
    assert len(entries) >= 6
    for e in entries:
        assert e["caption"] and e["notebook"] == "00_scaling.ipynb"
        assert html.escape(e["caption"]) in index, e["name"]
        for f in e["files"]:
            assert (out / "artefacts" / f).is_file() and f"artefacts/{f}" in index
    assert "at 25 m/s" in index, "the parameter reached the notebook"
    assert "notebooks/00_scaling.html" in index and "Dynamic scaling laws" in index
    assert "<table" in index, "tables are shown inline"
    assert "00_scaling.ipynb" in book.summary()


def write_parallel_book(folder, n=4):
    """``n`` notebooks that each save a table and a figure, the early ones slowest."""
    folder.mkdir(parents=True, exist_ok=True)
    meta = {"kernelspec": {"name": "python3", "language": "python", "display_name": "Python 3"},
            "language_info": {"name": "python"}}
    for i in range(1, n + 1):
        params = nbformat.v4.new_code_cell('output_dir: str = ""  # folder for artefacts',
                                           metadata={"tags": ["parameters"]})
        table = nbformat.v4.new_code_cell(
            f"import time\nimport pandas as pd\nimport sidlib as sid\ntime.sleep({0.6 * (n - i)})\n"
            f'sid.book.save_table(pd.DataFrame({{"x": [{i}]}}), "ch{i:02d}_table", output_dir,\n'
            f'                    caption="table of chapter {i}")')
        figure = nbformat.v4.new_code_cell(
            "import matplotlib.pyplot as plt\nfig, ax = plt.subplots()\nax.plot([0, 1])\n"
            f'sid.book.save_figure(fig, "ch{i:02d}_fig", output_dir, caption="figure of chapter {i}")')
        cells = [nbformat.v4.new_markdown_cell(f"# Chapter {i}"), params, table, figure]
        nbformat.write(nbformat.v4.new_notebook(cells=cells, metadata=meta),
                       folder / f"{i:02d}_chapter.ipynb")
    return folder


@pytest.fixture(scope="module")
def parallel_run(tmp_path_factory):
    """The four-chapter book of :func:`write_parallel_book` run on two jobs: (notebooks, out, book).

    Shared by the tests that read it (each notebook costs a kernel); a test that
    changes the output works on its own copy.
    """
    tmp = tmp_path_factory.mktemp("parallel")
    nb, out = write_parallel_book(tmp / "nb"), tmp / "out"
    return nb, out, sid.book.run_book(out, notebook_dir=nb, progress=False, jobs=2)


def test_notebooks_run_at_once_and_the_manifest_stays_in_chapter_order(parallel_run, tmp_path):
    nb, out, book = parallel_run
    assert not book.failed
    assert [c.name for c in book.chapters] == [f"{i:02d}_chapter.ipynb" for i in range(1, 5)]
    entries = sid.book.read_manifest(out / "artefacts")
    assert [e["name"] for e in entries] == [f"ch{i:02d}_{k}" for i in range(1, 5)
                                             for k in ("table", "fig")], "chapter, then save order"
    assert all(e["notebook"] == f"{e['name'][2:4]}_chapter.ipynb" for e in entries)
    assert not [p for p in (out / "artefacts").iterdir() if p.name.startswith(".")], \
        "no manifest fragment is left behind"
    seconds = json.loads((out / sid.book.RUN_MANIFEST).read_text())["seconds"]
    assert set(seconds) == {c.name for c in book.chapters} and seconds["01_chapter.ipynb"] > 1.0
    executed = nbformat.read(out / "notebooks" / "02_chapter.ipynb", as_version=4)
    shown = [o for o in executed.cells[-1].outputs if "image/png" in o.get("data", {})]
    assert len(shown) == 1, "the figure is shown once, from the saved PNG"
    assert shown[0]["metadata"]["image/png"]["width"] > 0

    serial = sid.book.run_book(tmp_path / "serial", notebook_dir=nb, progress=False, jobs=1)
    assert sid.book.read_manifest(tmp_path / "serial" / "artefacts") == entries
    assert [c.name for c in serial.chapters] == [c.name for c in book.chapters]


def test_a_rerun_of_one_chapter_replaces_only_its_own_manifest_entries(parallel_run, tmp_path):
    nb, ran, _ = parallel_run
    out = shutil.copytree(ran, tmp_path / "out")
    before = sid.book.read_manifest(out / "artefacts")
    assert len(before) == 8
    sid.book.run_book(out, notebook_dir=nb, only=["02"], progress=False)
    assert sid.book.read_manifest(out / "artefacts") == before


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True])
def test_a_jobs_count_below_one_or_not_whole_is_refused(tmp_path, jobs):
    with pytest.raises(SidlibError, match="jobs must be a whole number"):
        sid.book.run_book(tmp_path / "out", notebook_dir=write_tiny_book(tmp_path / "nb"), jobs=jobs)
    assert not (tmp_path / "out").exists()


def test_unknown_or_mistyped_parameter_is_refused_before_anything_is_written(tmp_path):
    out = tmp_path / "build"
    with pytest.raises(SidlibError, match="'f_max' is declared by no notebook.*they declare: "
                                          ".*f_max_hz"):
        sid.book.run_book(out, parameters={"f_max": 2.5})
    with pytest.raises(SidlibError, match="'f_max_hz' of 04_estimation.ipynb is float"):
        sid.book.run_book(out, parameters={"f_max_hz": "fast"})
    with pytest.raises(SidlibError, match="set by --out"):
        sid.book.run_book(out, parameters={"output_dir": "x"})
    assert not out.exists()


def test_failing_notebook_is_named_with_its_cell_and_the_others_still_run(tmp_path):
    book = sid.book.run_book(tmp_path / "out", notebook_dir=write_tiny_book(tmp_path / "nb", fail=True),
                             progress=False)
    assert [c.name for c in book.failed] == ["02_fails.ipynb"]
    err = book.failed[0].error
    assert "cell [4]" in err and "raise ValueError('boom')" in err and "ValueError: boom" in err
    assert (tmp_path / "out" / "artefacts" / "table_9_tiny.csv").is_file(), "01 ran"
    assert (tmp_path / "out" / "notebooks" / "02_fails.html").is_file()
    assert "failed" in (tmp_path / "out" / "index.html").read_text()


def test_out_folder_keeps_files_the_book_did_not_write(tmp_path):
    nb, out = write_tiny_book(tmp_path / "nb"), tmp_path / "out"
    out.mkdir()
    (out / "thesis.tex").write_text("mine")
    with pytest.raises(SidlibError, match="not empty and was not written by 'sidlib book'"):
        sid.book.run_book(out, notebook_dir=nb, progress=False)
    assert (out / "thesis.tex").read_text() == "mine" and len(list(out.iterdir())) == 1
    (out / "thesis.tex").unlink()

    sid.book.run_book(out, notebook_dir=nb, progress=False)
    (out / "notes.txt").write_text("mine")  # a user's file beside the book's
    book = sid.book.run_book(out, notebook_dir=nb, parameters={"name": "table_9_renamed"},
                             progress=False)
    assert not book.failed
    art = {p.name for p in (out / "artefacts").iterdir()}
    assert "table_9_renamed.csv" in art and "table_9_tiny.csv" not in art, "old artefacts go"
    assert (out / "notes.txt").read_text() == "mine", "the user's file stays"
    written = json.loads((out / sid.book.RUN_MANIFEST).read_text())["files"]
    assert "notes.txt" not in written and "artefacts/table_9_renamed.csv" in written

    (out / "artefacts" / "my_plot.png").write_bytes(b"mine")
    with pytest.raises(SidlibError, match="my_plot.png: not written by 'sidlib book'"):
        sid.book.run_book(out, notebook_dir=nb, progress=False)
    assert (out / "artefacts" / "my_plot.png").read_bytes() == b"mine"
    assert (out / "artefacts" / "table_9_renamed.csv").is_file(), "a refused run removes nothing"


def test_the_parameters_a_run_set_are_shown_in_its_index_and_recorded(tmp_path):
    nb, out = write_tiny_book(tmp_path / "nb"), tmp_path / "build"
    sid.book.run_book(out, notebook_dir=nb, parameters={"scale": 2.5}, progress=False)
    assert "<code>scale = 2.5</code>" in (out / "index.html").read_text()
    run = json.loads((out / sid.book.RUN_MANIFEST).read_text())
    assert run["parameters"] == {"scale": 2.5}
    sid.book.run_book(out, notebook_dir=nb, progress=False)           # the defaults again
    assert "Run with parameters set" not in (out / "index.html").read_text()
    assert "parameters" not in json.loads((out / sid.book.RUN_MANIFEST).read_text())
