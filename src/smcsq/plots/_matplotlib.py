"""matplotlib, imported for drawing: the first import of every module of this package
that uses matplotlib (each imports this before anything of matplotlib's).

matplotlib writes, as each of its ~100 Artist classes is defined, a docstring listing
every property of the class's ``set`` method (``matplotlib.artist.kwdoc``: ``dir``,
``inspect.getdoc`` and regular expressions over every setter's docstring). That was
a quarter of the CPU time of importing it (about 0.06 of 0.25 s,
``benchmarks/bench_plots.py``), for text only ``help()`` shows. While this module
imports matplotlib's figure, Agg and artist modules, those docstrings say where to find
the list instead; ``kwdoc`` itself is matplotlib's again afterwards, and nothing
that is drawn depends on it. When matplotlib's artists were imported before (by the
caller's own code), nothing is changed. The import runs without cyclic garbage
collection (it makes tens of thousands of long-lived objects, which each collection
scanned again).
"""

from __future__ import annotations

import sys

SHORT_DOC = "Properties: see the matplotlib documentation of this class."


def _import() -> bool:
    """Import what the figures use; True if the docstring tables were left out."""
    if "matplotlib.lines" in sys.modules:  # artists defined already: nothing to save
        import matplotlib.figure

        return False
    import gc

    import matplotlib.artist as artist

    kwdoc = artist.kwdoc
    artist.kwdoc = lambda _artist: SHORT_DOC  # type: ignore[assignment]
    collecting = gc.isenabled()
    gc.disable()  # (the import makes no garbage worth the collections' scans)
    try:
        import matplotlib.backends.backend_agg
        import matplotlib.collections
        import matplotlib.figure
        import matplotlib.legend  # noqa: F401
    finally:
        artist.kwdoc = kwdoc
        if collecting:
            gc.enable()
    return True


SHORTENED = _import()
