"""Every notebook runs top to bottom in a fresh kernel (short-run mode) and shows its
figures inline.

The kernel keeps its default (inline) matplotlib backend: ``MPLBACKEND`` is removed from
its environment, so a package import that switched the backend, or a figure that never
reached the output, shows up here as a missing ``image/png`` output."""

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat", reason="notebook extra not installed")
nbclient = pytest.importorskip("nbclient", reason="notebook extra not installed")

NOTEBOOKS = sorted((Path(__file__).resolve().parents[2] / "notebooks").glob("*.ipynb"))

#: notebook → the figures it is meant to show (each a cell's inline PNG).
MIN_IMAGES = {
    "01_paper_experiment": 3,  # Fig. 4 path, Fig. 5 time series, the three laws compared
    "02_linearization": 1,     # the pole map
    "03_robustness": 7,        # the campaigns: robustness, ε sweep map, LPJTS, calibration
    "04_lpjts": 5,             # exact ID on the plans, arch path, time series, demand, θ error
    "05_crossing_validation": 5,  # Λ traces, the hold, the replan (path, modes, torque), the
                                  # retry thresholds, campaign
    "05b_tracking_through_the_crossing": 4,  # nominal laws, perturbed errors, ε sweeps, LPJTS sweep
    "06_controller_comparison": 2,  # errors and torque per controller, the robust σ window
}


def test_the_analysis_notebooks_exist():
    assert {path.stem for path in NOTEBOOKS} == set(MIN_IMAGES)


def image_outputs(notebook) -> int:
    """Number of ``image/png`` outputs of the executed code cells."""
    return sum("image/png" in output.get("data", {})
               for cell in notebook.cells if cell.cell_type == "code"
               for output in cell.get("outputs", []))


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes_and_shows_its_figures(path, monkeypatch):
    monkeypatch.setenv("SINGULARITY_CROSSING_SHORT_RUN", "1")
    monkeypatch.delenv("MPLBACKEND", raising=False)
    notebook = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    errors = [output for cell in notebook.cells if cell.cell_type == "code"
              for output in cell.get("outputs", []) if output.get("output_type") == "error"]
    assert not errors
    images = image_outputs(notebook)
    print(f"{path.stem}: {images} inline images")
    assert images >= MIN_IMAGES[path.stem], (
        f"{path.stem} showed {images} figures, fewer than the {MIN_IMAGES[path.stem]} it "
        "is meant to show")
