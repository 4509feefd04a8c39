"""Every script in examples/ runs as a user would run it (a fresh process, an empty working
folder) and reaches its own independent check: the compiled C against the Python
controller bit for bit, the simulated stability against the linear gain margin, the sweep's
every run ok, the recording read back."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
#: script -> what its last lines must say
EXPECTED = {
    "c_export.py": "C equals Python bit for bit: True",
    "robustness_question.py": "simulation agrees with the margin: True",
    "sweep_from_python.py": "statuses: {'ok': 12}",
    "design_to_recording.py": "2 runs read back",
    "lqr_controller.py": "LQR steady error below 1 % of the step: True",
}


def test_every_example_is_tested():
    """Each script is run here, or used by another test (a controller module, say)."""
    here = Path(__file__)
    others = " ".join(t.read_text() for t in here.parent.glob("test_*.py") if t != here)
    untested = [p.name for p in EXAMPLES.glob("*.py")
                if p.name not in EXPECTED and p.name not in others]
    assert untested == []
    assert all((EXAMPLES / name).is_file() for name in EXPECTED)


@pytest.mark.parametrize("script", sorted(EXPECTED))
def test_example_runs(script, tmp_path):
    done = subprocess.run([sys.executable, str(EXAMPLES / script), str(tmp_path / "out")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert EXPECTED[script] in done.stdout, done.stdout


def test_tutorial_notebook_executes(tmp_path):
    """examples/tutorial.md as a notebook (jupytext), run cell by cell in a Jupyter kernel
    (nbclient): no cell fails, the recording is read back and the map agrees with the gain
    margins. Outputs are not written back to the file."""
    import jupytext
    from nbclient import NotebookClient

    source = EXAMPLES / "tutorial.md"
    before = source.read_text()
    nb = jupytext.read(source)
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    text = "\n".join(out.get("text", "") for cell in nb.cells if cell.cell_type == "code"
                     for out in cell.get("outputs", []))
    assert "['oADRC-A', 'oADRC-B', 'eADRC']" in text
    assert "simulation agrees with the margins away from them (factor 1.25): True" in text
    assert (tmp_path / "tutorial.rrd").is_file() and (tmp_path / "tutorial_map.png").is_file()
    assert source.read_text() == before
