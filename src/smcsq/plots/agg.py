"""An Agg canvas that draws plain text faster and pixel for pixel as matplotlib's.

Text was the largest part of drawing a run's figures (``benchmarks/bench_plots.py``):
matplotlib 3.11's Agg renderer shapes each string again on every draw (about 0.1-0.5 ms
a string through FreeType and libraqm, for 60-110 strings a figure) and computes a
rotation matrix per glyph with numpy. :class:`TextCachingRenderer` keeps the shaped
glyphs and the measured extents of each (string, font, resolution) for the process, and
computes the matrix once per string; every glyph is then rendered and composited
exactly as matplotlib does (tests/test_plots.py compares the buffers of a run's
figures with matplotlib's own renderer). Mathtext, and any matplotlib whose renderer
lacks the methods this relies on (:data:`SUPPORTED`), goes through matplotlib's code.
"""

from __future__ import annotations

import math
import os
import threading
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg, get_hinting_flag
from matplotlib.ft2font import FT2Font

try:
    from matplotlib.ft2font import RenderMode
except ImportError:  # matplotlib < 3.10
    RenderMode = None

#: The private matplotlib methods :meth:`TextCachingRenderer.draw_text` repeats
#: (matplotlib 3.10 and later); without them the stock renderer is used.
SUPPORTED = (RenderMode is not None and all(
    hasattr(FT2Font, name) for name in ("_layout", "_set_transform", "_render_glyph"))
    and hasattr(RendererAgg, "_draw_text_glyphs_and_boxes"))
# Entries kept per cache before it starts again (a sweep's figures name a few hundred
# strings; a long-lived process drawing ever new ones does not grow without bound).
MAX_ENTRIES = 20000
# The shaped glyphs hold the FT2Font objects they are rendered with. matplotlib keeps
# one per font file and thread, and new ones in a forked child (the parent's share its
# file offsets); so are these: keyed by thread, and forgotten in a forked child.
_LAYOUTS: dict[tuple[Any, ...], list[tuple[Any, int, float, float]]] = {}
_EXTENTS: dict[tuple[Any, ...], tuple[float, float, float]] = {}
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_LAYOUTS.clear)


def _font_key(prop: Any) -> tuple[Any, ...] | None:
    """Everything a FontProperties says (what its own hash is made of); None if it
    holds something unhashable."""
    key = tuple(vars(prop).items())
    try:
        hash(key)
    except TypeError:
        return None
    return key


class TextCachingRenderer(RendererAgg):
    """matplotlib's Agg renderer, with plain text's shaping and extents cached."""

    def draw_text(self, gc: Any, x: float, y: float, s: str, prop: Any, angle: float,
                  ismath: Any = False, mtext: Any = None) -> None:
        font_key = _font_key(prop) if not ismath else None
        if font_key is None:
            return super().draw_text(gc, x, y, s, prop, angle, ismath, mtext)
        flags = get_hinting_flag()
        features = mtext.get_fontfeatures() if mtext is not None else None
        language = mtext.get_language() if mtext is not None else None
        if isinstance(features, list):
            features = tuple(features)
        key = (s, font_key, self.dpi, flags, features, language, threading.get_ident())
        glyphs = _LAYOUTS.get(key)
        if glyphs is None:
            font = self._prepare_font(prop)
            items = font._layout(s, flags=flags, features=features, language=language)
            glyphs = [(item.ft_object, item.glyph_index, item.x, item.y) for item in items]
            if len(_LAYOUTS) >= MAX_ENTRIES:
                _LAYOUTS.clear()
            _LAYOUTS[key] = glyphs
        # As RendererAgg._draw_text_glyphs_and_boxes (no slant, no extension, no boxes),
        # with the rotation matrix computed once for the string.
        size = prop.get_size_in_points()
        cos = math.cos(math.radians(angle))
        sin = math.sin(math.radians(angle))
        matrix = [[round(0x10000 * cos), round(-0x10000 * sin)],
                  [round(0x10000 * sin), round(0x10000 * cos)]]
        antialiased = gc.get_antialiased()
        mode = RenderMode.NORMAL if antialiased else RenderMode.MONO
        height = self.height
        composite = self._renderer.draw_text_image
        for font, glyph_index, dx, dy in glyphs:  # dy is upwards
            font.set_size(size, self.dpi)
            font._set_transform(matrix, [round(0x40 * (x + dx * cos - dy * sin)),
                                         round(0x40 * (height - y + dx * sin + dy * cos))])
            bitmap = font._render_glyph(glyph_index, flags, mode)
            buffer = bitmap.buffer
            if not antialiased:
                buffer *= 0xff
            composite(buffer, bitmap.left, int(height) - bitmap.top + buffer.shape[0], 0, gc)
        return None

    def get_text_width_height_descent(self, s: str, prop: Any,
                                      ismath: Any) -> tuple[float, float, float]:
        font_key = _font_key(prop) if ismath is False else None
        if font_key is None:
            return super().get_text_width_height_descent(s, prop, ismath)
        key = (s, font_key, self.dpi, get_hinting_flag())
        extent = _EXTENTS.get(key)
        if extent is None:
            extent = super().get_text_width_height_descent(s, prop, ismath)
            if len(_EXTENTS) >= MAX_ENTRIES:
                _EXTENTS.clear()
            _EXTENTS[key] = extent
        return extent


class Canvas(FigureCanvasAgg):
    """FigureCanvasAgg drawing with :class:`TextCachingRenderer` (where
    :data:`SUPPORTED`); the same pixels."""

    def get_renderer(self) -> RendererAgg:
        if not SUPPORTED:
            return super().get_renderer()
        w, h = self.get_width_height(physical=True)
        key = w, h, self.figure.dpi
        if getattr(self, "_lastKey", None) != key or not isinstance(
                getattr(self, "renderer", None), TextCachingRenderer):
            self.renderer = TextCachingRenderer(w, h, self.figure.dpi)
            self._lastKey = key
        return self.renderer

