"""The report's stacked time figures written directly as SVG, without building a matplotlib
figure.

A run page's figures were 0.1 s of CPU each in matplotlib, most of it laying out text and
ticks that this page never changes; here the same figure costs a few milliseconds: the traces
(already decimated to the axes' pixel columns by :func:`cosim.report.figures.envelope`) become
polylines, the ticks come from matplotlib's own locator and formatter (the ones its axes use,
:func:`ticks`), and the text is SVG ``<text>`` drawn by the browser in DejaVu Sans, the font
matplotlib draws with. The layout is matplotlib's: the same figure size, margins, limits with 5 %
margins (:func:`autoscale`), tick lengths, grid, spines and an upper-right legend.

The same writer draws the report's other figures: log-frequency axes (:func:`log_ticks`,
:func:`log_autoscale`: matplotlib's ``LogLocator`` and ``LogFormatterSciNotation`` with its minor
ticks), markers (circle, square, diamond, star, dash), text inside the axes, legends outside the
axes, x-y panels side by side with equal aspect (:func:`equal_aspect`, matplotlib's
``adjustable="box"``) and a figure title.

Where the axes go, their limits and ticks are :mod:`cosim.report.svg_scale`'s. Coordinates are
pixels at :data:`DPI` (the ``viewBox``); the image is as wide as the matplotlib SVG it replaces
(``width`` in pt).
"""
from __future__ import annotations

import base64
import functools
import math
import os
from dataclasses import dataclass, field
from xml.sax.saxutils import escape, quoteattr

import numpy as np

# The axes' boxes, scales and ticks (and the resolution and tick font they depend on) are
# svg_scale's; the figure modules reach them through this module, the one they draw with.
from cosim.report.svg_scale import (DPI, FONT_PT, PT, _forward, autoscale,  # noqa: F401
                                    equal_aspect, grid_boxes, log_autoscale, log_ticks,
                                    tick_label_svg, ticks)

LEGEND_PT = 8.0
TITLE_PT = 1.2 * FONT_PT  # matplotlib's "large"
FAMILY = "'DejaVu Sans', 'Bitstream Vera Sans', sans-serif"
#: matplotlib's tab10 cycle (the colours a trace without its own gets, in order).
CYCLE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
         "#7f7f7f", "#bcbd22", "#17becf")
#: Dash patterns in units of the line width (matplotlib's lines.*_pattern, scaled by width).
_DASHES = {"-": None, "solid": None, "--": (3.7, 1.6), "dashed": (3.7, 1.6),
           ":": (1.0, 1.65), "dotted": (1.0, 1.65), "-.": (6.4, 1.6, 1.0, 1.6),
           "dashdot": (6.4, 1.6, 1.0, 1.6)}
_ASCENT, _DESCENT = 0.928, 0.236  # DejaVu Sans, in em
#: matplotlib lays a line of text out by the metrics of "lp": 0.76 em above the baseline,
#: 1 em in all (measured on its Agg renderer, DejaVu Sans).
_LP_ASCENT, _LP_HEIGHT = 0.76, 1.0
_LINE = 1.2 * _LP_ASCENT  # baseline to baseline in a text of several lines (linespacing 1.2)


@functools.lru_cache(maxsize=None)
def _advance(ch: str) -> float:
    """Advance width of ``ch`` in DejaVu Sans, in em (matplotlib's copy of the font)."""
    from matplotlib import font_manager

    font = _font(font_manager.findfont("DejaVu Sans"))
    glyph = font.load_char(ord(ch)) if font.get_char_index(ord(ch)) else font.load_char(ord("M"))
    return glyph.linearHoriAdvance / 65536.0 / 100.0


@functools.lru_cache(maxsize=2)
def _font(path: str):
    from matplotlib.ft2font import FT2Font

    font = FT2Font(path)
    font.set_size(100.0, 72.0)  # 100 px per em: advances read in hundredths of an em
    return font


# FreeType reads a glyph from the font file when first asked for it, through the file FT2Font
# opened: a process forked after that (a batch row from the fork server, whose warm-up draws
# figures) would share the file's offset with its siblings, and two rows reading glyphs at
# once got each other's bytes: "invalid outline" errors, or a wrong advance without one. A
# child opens the font again; the advances measured before the fork stay cached.
os.register_at_fork(after_in_child=_font.cache_clear)


def text_width(text: str, size_pt: float) -> float:
    """Width in pixels of ``text`` at ``size_pt`` (sum of advances, no kerning: within a few
    per cent of the browser's, which is what sizing a legend box needs)."""
    return sum(_advance(c) for c in text) * size_pt * PT


@dataclass
class Line:
    """One drawn curve: data ``x``, ``y`` (NaN breaks it), legend ``label`` ('' for none),
    colour, width in pt and dash pattern (matplotlib linestyle)."""

    x: np.ndarray
    y: np.ndarray
    label: str
    color: str
    width: float
    linestyle: str = "-"
    alpha: float = 1.0
    horizontal: bool = False  # a reference line across the whole axes at y[0]
    marker: str = ""  # one of MARKERS ('' for none); linestyle "none" draws markers only
    markersize: float = 6.0  # pt (matplotlib's lines.markersize)
    fillstyle: str = "full"  # or "none": the marker's outline only


#: Markers drawn (matplotlib's names): circle, square, diamond, five-pointed star, dash.
MARKERS = ("o", "s", "D", "*", "_")


def line_style(style: dict, default_color: str, width: float, markers: bool = False) -> dict:
    """matplotlib keyword style (color, ls/linestyle, lw/linewidth, alpha; with ``markers``
    also marker, ms/markersize, fillstyle) -> Line fields; any other key is refused (it would
    be dropped silently)."""
    from matplotlib.colors import to_hex

    aliases = {"c": "color", "ls": "linestyle", "lw": "linewidth", "ms": "markersize"}
    known = {"color", "linestyle", "linewidth", "alpha"}
    if markers:
        known |= {"marker", "markersize", "fillstyle"}
    out = {aliases.get(k, k): v for k, v in style.items()}
    unknown = sorted(set(out) - known)
    what = "figure" if markers else "time figure"
    if unknown:
        raise ValueError(f"{what}: style keys {unknown} are not drawn (known: "
                         f"{sorted(known | {k for k, v in aliases.items() if v in known})})")
    ls = out.get("linestyle", "-")
    if ls not in _DASHES and not (markers and ls == "none"):
        raise ValueError(f"{what}: line style {ls!r} is not one of {sorted(_DASHES)}")
    fields = {"color": to_hex(out.get("color", default_color)), "linestyle": ls,
              "width": float(out.get("linewidth", width)), "alpha": float(out.get("alpha", 1.0))}
    if markers:
        marker = out.get("marker", "") or ""
        if marker not in MARKERS + ("",):
            raise ValueError(f"{what}: marker {marker!r} is not one of {list(MARKERS)}")
        fill = out.get("fillstyle", "full")
        if fill not in ("full", "none"):
            raise ValueError(f"{what}: fillstyle {fill!r} is not 'full' or 'none'")
        fields.update(marker=marker, markersize=float(out.get("markersize", 6.0)),
                      fillstyle=fill)
    return fields


@dataclass
class Text:
    """Text inside an axes: ``x`` as a fraction of the axes' width, ``y`` in data units
    (matplotlib's ``get_yaxis_transform()``), anchored at its end (``ha="right"``) or start,
    centred vertically on ``y``."""

    x: float
    y: float
    text: str
    size_pt: float = LEGEND_PT
    anchor: str = "end"
    color: str = "#000000"


@dataclass
class Axes:
    """One panel: its box in pixels (``x0``, ``y0`` top left, ``w``, ``h``), limits, lines and
    labels; each axis "linear" or "log"; the legend "upper right" inside the axes, "outside"
    (right of it, top aligned: matplotlib's ``loc="upper left", bbox_to_anchor=(1.02, 1),
    borderaxespad=0``) or "below" (centred under it at ``bbox_to_anchor=(0.5, -0.14)``)."""

    x0: float
    y0: float
    w: float
    h: float
    xlim: tuple
    ylim: tuple
    lines: list
    ylabel: str = ""
    xlabel: str = ""  # drawn with its tick labels only on the bottom panel (or xticks=True)
    title: str = ""
    xscale: str = "linear"
    yscale: str = "linear"
    texts: list = field(default_factory=list)
    legend: str = "upper right"
    legend_pt: float = LEGEND_PT
    legend_ncols: int | None = None  # None: as many (up to 4) as fit
    legend_drop: float = 0.14  # "below": the legend's top this fraction of h under the axes
    xticks: bool | None = None  # x tick labels and label; None: the bottom panel only

    def px(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Data -> pixel coordinates (y grows downwards)."""
        (xa, xb), (ya, yb) = (_forward(self.xscale, self.xlim),
                              _forward(self.yscale, self.ylim))
        px = self.x0 + (_forward(self.xscale, x) - xa) * (self.w / (xb - xa))
        py = self.y0 + self.h - (_forward(self.yscale, y) - ya) * (self.h / (yb - ya))
        return px, py


def _dash_attr(line: Line) -> str:
    pattern = _DASHES[line.linestyle]
    if pattern is None:
        return ""
    return ' stroke-dasharray="' + " ".join(f"{d * line.width * PT:.2f}" for d in pattern) + '"'


def _stroke(line: Line) -> str:
    alpha = f' stroke-opacity="{line.alpha:g}"' if line.alpha != 1.0 else ""
    # matplotlib's cap styles: projecting (square) for solid lines, butt for dashes (a
    # square cap would fill the gaps of a thin dashed line).
    cap = "square" if _DASHES.get(line.linestyle) is None else "butt"
    return (f'fill="none" stroke="{line.color}" stroke-width="{line.width * PT:.2f}"'
            f'{_dash_attr(line)}{alpha} stroke-linecap="{cap}" stroke-linejoin="round"')


def _polylines(ax: Axes, line: Line) -> list[str]:
    """The line as one polyline per run of finite samples: a NaN is a gap, never bridged."""
    if line.linestyle == "none":
        return []
    if line.horizontal:
        _, y = ax.px([ax.xlim[0]], line.y[:1])
        return [f'<polyline points="{ax.x0:.2f},{y[0]:.2f} {ax.x0 + ax.w:.2f},{y[0]:.2f}" '
                f'{_stroke(line)}/>']
    x, y = ax.px(line.x, line.y)
    finite = np.isfinite(x) & np.isfinite(y)
    if not finite.any():
        return []
    # Runs of finite samples: split where finiteness changes, keep the finite runs.
    edges = np.flatnonzero(np.diff(finite.astype(np.int8))) + 1
    out = []
    for run in np.split(np.arange(len(x)), edges):
        if finite[run[0]] and len(run) >= 2:
            pts = np.empty(2 * len(run))
            pts[0::2], pts[1::2] = x[run], y[run]
            text = ("%.2f,%.2f " * len(run)) % tuple(pts.tolist())
            out.append(f'<polyline points="{text[:-1]}" {_stroke(line)}/>')
    return out


def _marker_shape(marker: str, size_px: float) -> str:
    """Relative path of one marker around its centre (matplotlib's marker paths: circle of
    diameter ``size``, square of side ``size``, the square turned 45 degrees, the five-pointed
    star of outer diameter ``size`` and inner radius 0.382 of the outer, a dash ``size``
    long)."""
    r = 0.5 * size_px
    if marker == "o":
        arc = f"a{r:.2f} {r:.2f} 0 1 0"
        return f"m{-r:.2f} 0{arc} {2 * r:.2f} 0{arc} {-2 * r:.2f} 0z"
    if marker == "s":
        return f"m{-r:.2f} {-r:.2f}h{2 * r:.2f}v{2 * r:.2f}h{-2 * r:.2f}z"
    if marker == "D":
        d = size_px * math.sqrt(0.5)
        return f"m0 {-d:.2f}l{d:.2f} {d:.2f}l{-d:.2f} {d:.2f}l{-d:.2f} {-d:.2f}z"
    if marker == "_":
        return f"m{-r:.2f} 0h{2 * r:.2f}"
    # '*': vertices alternate between the outer and the inner circle, the first at the top.
    angles = np.pi / 2 + np.arange(10) * np.pi / 5
    radii = np.where(np.arange(10) % 2 == 0, r, 0.381966 * r)
    xs, ys = radii * np.cos(angles), -radii * np.sin(angles)
    steps = np.diff(np.r_[0.0, xs]), np.diff(np.r_[0.0, ys])
    return (f"m{steps[0][0]:.2f} {steps[1][0]:.2f}"
            + "".join(f"l{dx:.2f} {dy:.2f}" for dx, dy in zip(steps[0][1:], steps[1][1:])) + "z")


def _marker_attrs(line: Line) -> str:
    fill = line.color if line.fillstyle == "full" and line.marker != "_" else "none"
    return (f'fill="{fill}" stroke="{line.color}" stroke-width="{PT:.2f}" '
            'stroke-linejoin="miter"')


def _markers(ax: Axes, line: Line) -> list[str]:
    """One path of every finite point's marker: each starts with an absolute move to its data
    point (so its vertex is the point's pixel position), then the marker's shape."""
    if not line.marker:
        return []
    x, y = ax.px(line.x, line.y)
    finite = np.isfinite(x) & np.isfinite(y)
    if not finite.any():
        return []
    shape = _marker_shape(line.marker, line.markersize * PT)
    d = "".join(f"M{a:.2f} {b:.2f}{shape}" for a, b in zip(x[finite], y[finite]))
    return [f'<path class="markers" d="{d}" {_marker_attrs(line)}/>']


def _text(x: float, y: float, text: str, size_pt: float, anchor: str = "start",
          rotate: bool = False, weight: str = "", color: str = "", markup: str = "",
          cls: str = "") -> str:
    transform = f' transform="rotate(-90 {x:.2f} {y:.2f})"' if rotate else ""
    bold = f' font-weight="{weight}"' if weight else ""
    fill = f' fill="{color}"' if color else ""
    kind = f'class="{cls}" ' if cls else ""
    return (f'<text {kind}x="{x:.2f}" y="{y:.2f}" font-size="{size_pt * PT:.2f}" '
            f'text-anchor="{anchor}"{bold}{fill}{transform}>{markup or escape(text)}</text>')


def _lines_text(x: float, y: float, text: str, size_pt: float) -> str:
    r"""Text of several lines (``\n``), the first baseline at ``y``, the next ones at
    matplotlib's spacing (1.2 times the height of "lp" above its baseline)."""
    first, *rest = text.split("\n")
    tail = "".join(f'<tspan x="{x:.2f}" dy="{_LINE * size_pt * PT:.2f}">{escape(r)}</tspan>'
                   for r in rest)
    return _text(x, y, "", size_pt, markup=escape(first) + tail)


class Legend:
    """A legend laid out as matplotlib's (borderpad 0.4, labelspacing 0.5, handlelength 2,
    handletextpad 0.8, columnspacing 2 em of its font; columns filled top to bottom, the first
    ones one entry longer; a label of several lines is as tall as its lines)."""

    def __init__(self, entries: list[Line], ncols: int, size_pt: float = LEGEND_PT):
        self.entries, self.ncols, self.size_pt = entries, ncols, size_pt
        self.em = em = size_pt * PT
        self.columns = [list(c) for c in np.array_split(np.arange(len(entries)), ncols)
                        if len(c)]
        self.widths = [max(text_width(line, size_pt) for k in c
                           for line in entries[k].label.split("\n"))
                       + 2.8 * em for c in self.columns]
        self.row = _LP_HEIGHT * em
        self.heights = [self.row + _LINE * em * entries[k].label.count("\n")
                        for k in range(len(entries))]
        tallest = max(sum(self.heights[k] for k in c) + 0.5 * em * (len(c) - 1)
                      for c in self.columns)
        self.width = sum(self.widths) + 2.0 * em * (len(self.columns) - 1) + 0.8 * em
        self.height = tallest + 0.8 * em

    def svg(self, left: float, top: float) -> list[str]:
        em = self.em
        out = [f'<rect x="{left:.2f}" y="{top:.2f}" width="{self.width:.2f}" '
               f'height="{self.height:.2f}" rx="{0.2 * em:.2f}" fill="#ffffff" '
               f'fill-opacity="0.85" stroke="#cccccc" stroke-width="{PT:.2f}"/>']
        x = left + 0.4 * em
        for column, width in zip(self.columns, self.widths):
            y = top + 0.4 * em
            for k in column:
                entry = self.entries[k]
                mid = y + 0.5 * self.heights[k]
                if entry.linestyle != "none":
                    out.append(f'<polyline points="{x:.2f},{mid:.2f} {x + 2.0 * em:.2f},'
                               f'{mid:.2f}" {_stroke(entry)}/>')
                if entry.marker:
                    out.append(f'<path d="M{x + em:.2f} {mid:.2f}'
                               f'{_marker_shape(entry.marker, entry.markersize * PT)}" '
                               f'{_marker_attrs(entry)}/>')
                out.append(_lines_text(x + 2.8 * em, y + _LP_ASCENT * em, entry.label,
                                       self.size_pt))
                y += self.heights[k] + 0.5 * em
            x += width + 2.0 * em
        return out


def _legend(entries: list[Line], ax: Axes, fig_w: float, fig_h: float) -> tuple:
    """``(legend, left, top, fits)``: the axes' legend at its place; where the columns are
    not given, as many (up to 4) as fit inside the figure (one if none fits)."""
    pad = 0.5 * ax.legend_pt * PT  # borderaxespad

    def place(legend):
        if ax.legend == "outside":
            return ax.x0 + 1.02 * ax.w, ax.y0
        if ax.legend == "below":
            return (ax.x0 + 0.5 * ax.w - 0.5 * legend.width,
                    ax.y0 + (1.0 + ax.legend_drop) * ax.h + pad)
        return ax.x0 + ax.w - pad - legend.width, ax.y0 + pad

    def fits(legend, left, top):
        return left >= -0.5 and left + legend.width <= fig_w + 0.5 and top >= -0.5 \
            and top + legend.height <= fig_h + 0.5

    counts = [ax.legend_ncols] if ax.legend_ncols else range(min(4, len(entries)), 0, -1)
    for ncols in counts:
        legend = Legend(entries, min(ncols, len(entries)), ax.legend_pt)
        left, top = place(legend)
        if fits(legend, left, top):
            return legend, left, top, True
    return legend, left, top, False


def _ticks_of(ax: Axes, axis: str):
    """Major locations and labels (SVG markup), offset text, minor locations and labels."""
    lo, hi = ax.xlim if axis == "x" else ax.ylim
    length = ax.w if axis == "x" else ax.h
    if (ax.xscale if axis == "x" else ax.yscale) == "log":
        locs, labels, minor, minor_labels = log_ticks(lo, hi, length, axis)
        return (locs, [tick_label_svg(t) for t in labels], "", minor,
                [tick_label_svg(t) for t in minor_labels])
    locs, labels, offset = ticks(lo, hi, length, axis)
    return locs, [escape(t) for t in labels], offset, [], []


def _label_width(markup: str) -> float:
    """Width of a tick label's text (a raised exponent at 70 %)."""
    head, _, tail = markup.partition("<tspan")
    exponent = tail.partition(">")[2].partition("<")[0]
    return text_width(head, FONT_PT) + 0.7 * text_width(exponent, FONT_PT)


def _axes_svg(ax: Axes, k: int, bottom: bool, audit: tuple[list, list],
              size: tuple[float, float]) -> list[str]:
    """Grid, lines and markers (clipped to the box), spines, ticks, labels, texts and legend
    of one panel."""
    tick, minor_tick = 3.5 * PT, 2.0 * PT
    pad = 3.5 * PT
    font = FONT_PT * PT
    xt, xl, xoff, xm, xml = _ticks_of(ax, "x")
    yt, yl, yoff, ym, yml = _ticks_of(ax, "y")
    gx, _ = ax.px(xt, np.ones(len(xt)))
    _, gy = ax.px(np.ones(len(yt)), yt)
    mx, _ = ax.px(xm, np.ones(len(xm)))
    _, my = ax.px(np.ones(len(ym)), ym)
    x1, y1 = ax.x0 + ax.w, ax.y0 + ax.h
    grid = (f'stroke="#b0b0b0" stroke-opacity="0.3" stroke-width="{0.8 * PT:.2f}" '
            'stroke-linecap="square"')
    scales = "" if ax.xscale == ax.yscale == "linear" else \
        f' data-xscale="{ax.xscale}" data-yscale="{ax.yscale}"'
    (xa, xb), (ya, yb) = map(float, ax.xlim), map(float, ax.ylim)
    out = [f'<g class="axes" data-xlim="{xa!r} {xb!r}" data-ylim="{ya!r} {yb!r}"{scales}>',
           f'<clipPath id="c{k}"><rect x="{ax.x0:.2f}" y="{ax.y0:.2f}" width="{ax.w:.2f}" '
           f'height="{ax.h:.2f}"/></clipPath>']
    path = "".join(f"M{x:.2f} {ax.y0:.2f}V{y1:.2f}" for x in gx) + \
        "".join(f"M{ax.x0:.2f} {y:.2f}H{x1:.2f}" for y in gy)
    if path:
        out.append(f'<path d="{path}" {grid}/>')
    out.append(f'<g clip-path="url(#c{k})">')
    for line in ax.lines:
        label = f' data-label={quoteattr(line.label)}' if line.label else ""
        out.append(f"<g{label}>" + "".join(_polylines(ax, line) + _markers(ax, line))
                   + "</g>")
    out.append("</g>")
    for t in ax.texts:
        _, y = ax.px([1.0], [t.y])
        out.append(_text(ax.x0 + t.x * ax.w, y[0] + 0.5 * (_ASCENT - _DESCENT) * t.size_pt * PT,
                         t.text, t.size_pt, t.anchor, color=t.color))
    axis = f'stroke="#000000" stroke-width="{0.8 * PT:.2f}" stroke-linecap="square"'
    out.append(f'<path d="M{ax.x0:.2f} {ax.y0:.2f}V{y1:.2f}H{x1:.2f}" fill="none" {axis}/>')
    marks = "".join(f"M{x:.2f} {y1:.2f}v{tick:.2f}" for x in gx) + \
        "".join(f"M{ax.x0:.2f} {y:.2f}h{-tick:.2f}" for y in gy)
    if marks:
        out.append(f'<path d="{marks}" {axis}/>')
    minor = "".join(f"M{x:.2f} {y1:.2f}v{minor_tick:.2f}" for x in mx) + \
        "".join(f"M{ax.x0:.2f} {y:.2f}h{-minor_tick:.2f}" for y in my)
    if minor:
        out.append(f'<path d="{minor}" stroke="#000000" stroke-width="{0.6 * PT:.2f}" '
                   'stroke-linecap="square"/>')
    widest = 0.0
    for y, label, length in [*zip(gy, yl, [tick] * len(gy)),
                             *zip(my, yml, [minor_tick] * len(my))]:
        if label:
            out.append(_text(ax.x0 - length - pad, y + 0.36 * font, "", FONT_PT, "end",
                             markup=label, cls="yt"))
            widest = max(widest, _label_width(label))
    if yoff:
        out.append(_text(ax.x0, ax.y0 - 0.3 * font, yoff, FONT_PT))
    out.append(_text(ax.x0 - tick - pad - widest - 4.0 * PT - _DESCENT * font,
                     ax.y0 + 0.5 * ax.h, ax.ylabel, FONT_PT, "middle", rotate=True))
    if bottom:
        for x, label, length in [*zip(gx, xl, [tick] * len(gx)),
                                 *zip(mx, xml, [minor_tick] * len(mx))]:
            if label:
                out.append(_text(x, y1 + length + pad + _LP_ASCENT * font, "", FONT_PT,
                                 "middle", markup=label, cls="xt"))
        if xoff:
            out.append(_text(x1, y1 + tick + pad + 2.2 * font, xoff, FONT_PT, "end"))
        out.append(_text(ax.x0 + 0.5 * ax.w, y1 + tick + pad + _LP_HEIGHT * font
                         + 4.0 * PT + _LP_ASCENT * font, ax.xlabel, FONT_PT, "middle"))
    if ax.title:
        # matplotlib's axes title: its baseline axes.titlepad (6 pt) above the axes.
        out.append(_text(ax.x0 + 0.5 * ax.w, ax.y0 - 6.0 * PT, ax.title, TITLE_PT, "middle"))
    legend_texts, unlabelled = audit
    entries = [ln for ln in ax.lines if ln.label]
    if entries:
        legend, left, top, fits = _legend(entries, ax, *size)
        out += legend.svg(left, top)
        legend_texts += [e.label for e in entries]
        if not fits:
            unlabelled += [f"{e.label} (legend clipped)" for e in entries]
    # A curve without an entry is named when it looks like a labelled one (the lower half
    # of a clearance pair); any other is reported.
    named = {(e.color, e.linestyle, e.marker) for e in entries}
    unlabelled += [f"unlabelled curve {ln.color} {ln.linestyle}" for ln in ax.lines
                   if not ln.label and (ln.color, ln.linestyle, ln.marker) not in named]
    out.append("</g>")
    return out


def figure_svg(axes: list[Axes], width_in: float, height_in: float,
               suptitle: str = "") -> tuple[str, list, list]:
    """``(SVG text, legend texts, unlabelled curves)`` of a figure of ``axes`` (by default the
    last one carries the x tick labels and x label) under an optional figure title
    (matplotlib's ``suptitle``: "large", its top at 0.98 of the height)."""
    w, h = width_in * DPI, height_in * DPI
    audit: tuple[list, list] = ([], [])
    body = []
    for k, ax in enumerate(axes):
        bottom = ax.xticks if ax.xticks is not None else k == len(axes) - 1
        body += _axes_svg(ax, k, bottom, audit, (w, h))
    if suptitle:
        body.append(_text(0.5 * w, 0.02 * h + _LP_ASCENT * TITLE_PT * PT, suptitle, TITLE_PT,
                          "middle"))
    head = ('<?xml version="1.0" encoding="utf-8" standalone="no"?>\n'
            f'<svg xmlns="http://www.w3.org/2000/svg" width="{width_in * 72:g}pt" '
            f'height="{height_in * 72:g}pt" viewBox="0 0 {w:g} {h:g}" '
            f'font-family="{FAMILY}" fill="#000000">'
            f'<rect width="{w:g}" height="{h:g}" fill="#ffffff"/>')
    return head + "".join(body) + "</svg>", audit[0], audit[1]


def data_uri(svg: str) -> str:
    return "data:image/svg+xml;base64," + base64.b64encode(svg.encode("utf-8")).decode("ascii")
