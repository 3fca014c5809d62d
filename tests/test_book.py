"""The book's notebooks run with papermill on small synthetic data, as `make book` runs them."""

from pathlib import Path

import nbformat
import pytest

from data_synth.generate import render_sequence

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def small_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    for scenario, n in (("no", 120), ("expressions", 150), ("dialog", 300)):
        render_sequence(scenario, root / scenario, seed=1, n_frames=n, progress=False)
    return root


def test_synthetic_faces_page_runs(small_data, tmp_path):
    import papermill as pm

    out = tmp_path / "synthetic_faces.ipynb"
    static = tmp_path / "_static"
    pm.execute_notebook(str(ROOT / "book" / "synthetic_faces.ipynb"), str(out), cwd=str(tmp_path),
                        parameters={"data_dir": str(small_data), "static_dir": str(static)},
                        kernel_name="python3", progress_bar=False)
    nb = nbformat.read(out, as_version=4)
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 6          # the dialog strip, two landmark strips, three timelines
    html = "".join(o["data"].get("text/html", "") for o in outputs if "data" in o)
    assert html.count("<video") == 3
    assert sorted(p.name for p in (static / "videos").iterdir()) == ["dialog.mp4", "expressions.mp4", "no.mp4"]


def test_appearance_model_page_runs(small_data, tmp_path):
    import papermill as pm

    out = tmp_path / "appearance_model.ipynb"
    pm.execute_notebook(str(ROOT / "book" / "appearance_model.ipynb"), str(out), cwd=str(tmp_path),
                        parameters={"data_dir": str(small_data), "basin_frames": 4},
                        kernel_name="python3", progress_bar=False)
    nb = nbformat.read(out, as_version=4)
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert sum("image/png" in o.get("data", {}) for o in outputs) >= 5
    glued = {o["metadata"]["scrapbook"]["name"]: o["data"] for o in outputs
             if "scrapbook" in o.get("metadata", {})}
    for s in ("no", "expressions", "dialog"):
        value = glued[f"{s}_mean_err"]["application/papermill.record/text/plain"]
        assert float(value) < 3.0                                  # percent of the inter-ocular distance


@pytest.mark.parametrize("grid", [{"n_groups": ["auto"], "junction": ["smooth"]}, {"n_groups": [], "n_neighbours": [10]}])
def test_the_sweep_page_refuses_a_grid_it_cannot_map(tmp_path, grid):
    """Its maps are K × n: another grid stops the page at once, saying so, before any tracking."""
    import papermill as pm
    from papermill.exceptions import PapermillExecutionError

    with pytest.raises(PapermillExecutionError, match="the maps need values of n_groups"):
        pm.execute_notebook(str(ROOT / "book" / "sweep.ipynb"), str(tmp_path / "sweep.ipynb"), cwd=str(tmp_path),
                            parameters={"grid": grid, "tracked_videos": {}, "sweep_dir": str(tmp_path / "sweep")},
                            kernel_name="python3", progress_bar=False)
    assert not (tmp_path / "sweep").exists()
