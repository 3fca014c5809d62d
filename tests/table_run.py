"""The reduced Table 1 run shared by tests/test_table1.py and `make expected`.

The book runs the paper's sizes (317, 1069 and 20000 frames); the test runs V1 and V2 at full
length and the dialog at 3000 frames, so that CI stays within minutes. Same seeds, same numbers.
"""

import platform
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: One recorded table per kind of machine (:func:`cpu_kind`): ``table1-<kind>.json``.
EXPECTED_DIR = ROOT / "tests" / "expected"
VIDEOS = (("no", "V1", None), ("expressions", "V2", None), ("dialog", "V3", 3000))
KINDS = ("position", "speed")
#: The columns of each side of the table (scores against the training video, and held out).
MODELS = {"training": ("ours", "ours_no_residuals", "ar2", "iid", "take2"),
          "heldout": ("ours", "ours_no_residuals", "ar2", "iid", "replay")}


def cpu_kind() -> str:
    """The kind of machine as far as the table's numbers go: the CPU's maker and its widest vector
    instructions (``AuthenticAMD-avx2``, ``GenuineIntel-avx512``), or the architecture elsewhere.

    Under make's pins the same code computes the same table on machines of one kind; two kinds can
    part in the last bits, which the 3000-frame dialog amplifies (README, tests/fingerprint.py).
    """
    from replicate.video import cpu_flags, cpu_info

    vendor = cpu_info().get("vendor_id")
    if vendor is None:
        return platform.machine().lower() or "unknown"
    flags = cpu_flags()
    return f"{vendor}-" + ("avx512" if "avx512f" in flags else "avx2" if "avx2" in flags else "sse")


def numpy_active_targets() -> list[str]:
    """numpy's dispatch targets that run on this machine (``X86_V3``; ``X86_V4`` or ``AVX512_*``
    where make's ``NPY_DISABLE_CPU_FEATURES`` does not hold them back)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return [t for t in __cpu_dispatch__ if __cpu_features__.get(t)]


def expected_file(kind: str, folder: Path = EXPECTED_DIR) -> Path:
    """The recorded table for machines of ``kind``; for a kind with none, one of the same maker,
    else any (the test then says which it compares with)."""
    recorded = sorted(folder.glob("table1-*.json"))
    if not recorded:
        raise FileNotFoundError(f"no recorded table in {folder}: run make expected")
    kinds = {p.stem.removeprefix("table1-"): p for p in recorded}
    maker = kind.split("-")[0]
    return kinds.get(kind) or next((p for k, p in kinds.items() if k.split("-")[0] == maker), recorded[0])


def _execute(scenario: str, label: str, workdir: Path) -> None:
    """Run the per-video template on one rendered video and its second take."""
    import papermill as pm

    data = workdir / "data"
    pm.execute_notebook(str(ROOT / "src" / "replicate" / "templates" / "behaviour_video.ipynb"), str(workdir / f"video_{scenario}.ipynb"),
                        cwd=str(workdir), kernel_name="python3", progress_bar=False,
                        extra_arguments=["--IPKernelApp.log_level=CRITICAL"], parameters=dict(
                            video=str(data / scenario / "video.mp4"), annotations=str(data / scenario / "annotations"),
                            name=scenario, label=label, reference_video=str(data / f"{scenario}-take2" / "video.mp4"),
                            reference_annotations=str(data / f"{scenario}-take2" / "annotations"),
                            render_seconds=4.0, results_dir=str(workdir / "results"), static_dir=str(workdir / "static")))


def run(workdir: Path) -> dict:
    """Render the data, run the per-video template for each video, and return the results.

    The three notebooks run two at a time, longest first, each in its own kernel: their numbers
    are those of one after another.
    """
    import json
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from data_synth.generate import render_sequence
    from replicate.processes import start_method

    workdir = Path(workdir)
    for scenario, _, frames in VIDEOS:
        render_sequence(scenario, workdir / "data" / scenario, seed=1, n_frames=frames, progress=False)
        render_sequence(scenario, workdir / "data" / f"{scenario}-take2", seed=2, n_frames=frames, progress=False)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context(start_method())) as pool:
        for done in [pool.submit(_execute, s, label, workdir) for s, label, _ in VIDEOS[::-1]]:
            done.result()
    return {s: json.loads((workdir / "results" / f"{s}.json").read_text()) for s, _, _ in VIDEOS}


def table(results: dict) -> dict:
    """The values CI checks: each cell's mean overlap (first seed), the visual claims' measures,
    the memorisation shares, and the spread ratios of ours and AR(2) (with the training's own
    piece-weighted spread)."""
    out = {}
    for s, r in results.items():
        out[s] = {f"{side}_{m}_{k}": round(r["scores"][side][m][k]["mu"], 4)
                  for side, models in MODELS.items() for m in models for k in KINDS}
        out[s].update({k: round(v, 3) for k, v in r["claims"].items()})
        out[s].update({f"memorisation_{k}": round(v, 3) for k, v in r["memorisation"].items()})
        out[s].update({f"dispersion_{m}_mode{i + 1}": round(v, 3) for m in ("ours", "ar2", "piece_weighted", "reference")
                       for i, v in enumerate(r["dispersion"][m])})
    return out


if __name__ == "__main__":
    import json
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        values = table(run(Path(tmp)))
    from replicate.io import write_text_atomic

    out = EXPECTED_DIR / f"table1-{cpu_kind()}.json"
    write_text_atomic(out, json.dumps(values, indent=1, sort_keys=True) + "\n")
    print(f"wrote {out}", file=sys.stderr)
