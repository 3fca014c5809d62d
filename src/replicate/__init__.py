"""A replication of Bettinger & Cootes, *A model of facial behaviour* (FG 2004).

``replicate.run_video(video, annotations, reference=...)`` runs the whole method on one video
(:mod:`replicate.run`); ``replicate.load_run(folder)`` reads a saved run back.
"""

__version__ = "0.1.0"
__all__ = ["run_video", "load_run", "VideoRun", "Evaluation"]

_LAZY = {"run_video": "run", "load_run": "run", "VideoRun": "run", "Evaluation": "results"}


def __getattr__(name):
    # imported on first use: `import replicate` stays cheap for the command line's --help
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
