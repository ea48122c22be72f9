"""The book's chapters: thin, parameterised, and every one runs from a fresh kernel with smoke
parameters via papermill.

nbval (in the same test command) runs the notebooks as stored with their
default parameters; these tests run the parameter path the book command uses
and check what each notebook declares it writes, its parameters cell and its
captions.  The book command itself is tested in ``test_book_command.py`` (a
module of its own, so that the test workers share the notebooks' kernels
between them).
"""

import ast
import json
import pathlib

import pytest

import sidlib as sid

papermill = pytest.importorskip("papermill")

BOOK = pathlib.Path(__file__).resolve().parents[1] / "book"
NOTEBOOKS = sorted(BOOK.glob("[0-9][0-9]*.ipynb"))


def _parameters_cells(nb):
    return [c for c in nb["cells"] if "parameters" in c.get("metadata", {}).get("tags", [])]


@pytest.mark.parametrize("nb_path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_thin_and_parameterised(nb_path):
    nb = json.loads(nb_path.read_text())
    cells = _parameters_cells(nb)
    assert len(cells) == 1, "exactly one cell tagged 'parameters'"
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code[0] is cells[0], "the parameters cell is the first code cell"
    src = "".join(cells[0]["source"])
    for name in ("seed", "campaign", "output_dir", "smoke"):
        assert f"{name}:" in src, f"parameter {name!r} missing"
    for c in code:
        s = "".join(c["source"])
        assert "sys.path" not in s and "%run" not in s and "!pip" not in s
    assert nb_path.stat().st_size < 200_000, "commit notebooks with outputs stripped"


@pytest.mark.parametrize("nb_path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_with_smoke_parameters_and_writes_its_artefacts(nb_path, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    papermill.execute_notebook(str(nb_path), str(tmp_path / nb_path.name),
                               parameters={"smoke": True, "seed": 1, "output_dir": str(out)},
                               kernel_name="python3", progress_bar=False, cwd=str(BOOK))
    declared = json.loads(nb_path.read_text())["metadata"].get("sidlib", {}).get("artefacts", [])
    written = sorted(p.name for p in out.iterdir())
    assert written, "the notebook wrote no table or figure into output_dir"
    for name in declared:
        assert name in written, f"declared artefact {name} not written"
    for p in out.glob("*table_*.csv"):
        import pandas as pd
        t = pd.read_csv(p, index_col=0)
        assert len(t) > 0 and t.index.is_unique, f"{p.name}: empty or duplicate index"


@pytest.mark.parametrize("nb_path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_parameters_cell_parses_without_warnings_and_is_typed_and_commented(nb_path, caplog):
    with caplog.at_level("WARNING"):
        params = papermill.inspect_notebook(str(nb_path))
    assert not [r for r in caplog.records if r.levelname == "WARNING"], caplog.text
    assert sid.book.notebook_parameters(nb_path) == params
    src = "".join(_parameters_cells(json.loads(nb_path.read_text()))[0]["source"])
    lines = [ln for ln in src.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    assert len(lines) == len(params), "one parameter per line, each parsed by papermill"
    for name, p in params.items():
        assert p["inferred_type_name"] != "None", f"{name}: no type annotation"
        assert p["help"].strip(), f"{name}: no comment saying what it is"


@pytest.mark.parametrize("nb_path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_every_save_call_gives_a_caption(nb_path):
    nb = json.loads(nb_path.read_text())
    calls = []
    for c in nb["cells"]:
        if c["cell_type"] == "code":
            src = "".join(c["source"])
            src = "\n".join(ln for ln in src.splitlines() if not ln.lstrip().startswith(("%", "!")))
            calls += [n for n in ast.walk(ast.parse(src)) if isinstance(n, ast.Call)
                      and getattr(n.func, "attr", None) in ("save_table", "save_figure")]
    assert calls, "the chapter saves no table or figure"
    for n in calls:
        assert "caption" in {k.arg for k in n.keywords}, f"line {n.lineno}: no caption="


def _reads_a_campaign(nb_path):
    help_ = sid.book.notebook_parameters(nb_path)["campaign"]["help"]
    return "unused" not in help_


@pytest.mark.parametrize("nb_path", [p for p in NOTEBOOKS if _reads_a_campaign(p)],
                         ids=[p.stem for p in NOTEBOOKS if _reads_a_campaign(p)])
def test_a_campaign_that_does_not_exist_is_an_error_never_a_simulation(nb_path, tmp_path):
    # a typo in the campaign's name once flew the quiet rig instead and printed its results
    with pytest.raises(papermill.PapermillExecutionError) as err:
        papermill.execute_notebook(str(nb_path), str(tmp_path / nb_path.name),
                                   parameters={"smoke": True, "campaign": "hawk_rouhg"},
                                   kernel_name="python3", progress_bar=False, cwd=str(BOOK))
    assert err.value.ename == "ManeuverError"
    assert "no campaign 'hawk_rouhg'" in err.value.evalue
    assert err.value.exec_count <= 5, "the campaign is checked before any work is done"


@pytest.mark.parametrize("nb_path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_committed_notebook_keeps_only_checked_outputs_and_no_run_metadata(nb_path):
    # outputs of the cells tagged keep_output only (nbval checks them); no execution
    # timestamps or papermill records, which change with every run
    nb = json.loads(nb_path.read_text())
    assert "papermill" not in nb["metadata"]
    for i, c in enumerate(nb["cells"]):
        assert set(c.get("metadata", {})) <= {"tags"}, f"cell {i}: run metadata {sorted(c['metadata'])}"
        if c["cell_type"] == "code" and "keep_output" not in c["metadata"].get("tags", []):
            assert not c["outputs"] and c["execution_count"] is None, f"cell {i}: unchecked output"
