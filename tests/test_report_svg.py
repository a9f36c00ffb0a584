"""The run pages' time figures written directly as SVG (cosim.report.svg_figure) against
matplotlib, the library whose figures they replace, as the independent reference:

- every polyline vertex is where matplotlib's own transform (``ax.transData`` of a figure of
  the same size, margins and limits) puts that data point, to the 0.01 px the SVG prints;
- the y limits are those matplotlib's autoscaling picks for the same lines (5 % margins);
- the ticks and their labels are those a matplotlib axes of the same size draws for the same
  limits (locations and text, offset text included);
- a NaN is a gap: no drawn segment joins the samples on either side of it;
- every trace and labelled reference line has its legend entry, and an unlabelled curve that
  looks like no labelled one is reported by the legend audit.
"""
from __future__ import annotations

import base64
import re

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
from matplotlib import pyplot as plt  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from cosim.report import figures as F  # noqa: E402
from cosim.report import svg_figure as S  # noqa: E402


def _svg(uri: str) -> str:
    return base64.b64decode(uri.split(",", 1)[1]).decode("utf-8")


def _axes(svg: str) -> list[dict]:
    """Per panel: limits, frame and the polylines of each labelled curve."""
    out = []
    for block in re.findall(r'<g class="axes".*?</g></g>', svg, flags=re.S):
        xlim = tuple(map(float, re.search(r'data-xlim="([^"]+)"', block)[1].split()))
        ylim = tuple(map(float, re.search(r'data-ylim="([^"]+)"', block)[1].split()))
        x, y, w, h = map(float, re.search(r'<clipPath id="c\d+"><rect x="([^"]+)" '
                                          r'y="([^"]+)" width="([^"]+)" height="([^"]+)"',
                                          block).groups())
        curves = {}
        for label, body in re.findall(r'<g data-label="([^"]*)">(.*?)</g>', block, flags=re.S):
            curves[label] = [np.array([list(map(float, p.split(","))) for p in pts.split()])
                             for pts in re.findall(r'<polyline points="([^"]+)"', body)]
        out.append(dict(xlim=xlim, ylim=ylim, box=(x, y, w, h), curves=curves))
    return out


def _matplotlib_twin(n_panels, titled, xlim, ylims):
    """A matplotlib figure of the time figure's size, margins and style (the report's
    matplotlib settings: 9 pt text, no offset) with these limits."""
    height = 1.0 + 1.8 * n_panels
    fig = Figure(figsize=(8.0, height), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(n_panels, 1, sharex=True, squeeze=False)[:, 0]
    F._margins(fig, 8.0, height, top=0.45 if titled else 0.15)
    for ax, ylim in zip(axes, ylims):
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
    return fig, axes


def test_vertices_are_where_matplotlib_puts_the_data():
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(0.0, 37.0, 500))  # fewer samples than pixel columns: all drawn
    panels = [F.Panel("x (um)", [F.Trace("plant.x", t, 80.0 * np.sin(t))],
                      [(120.0, "limit", {"color": "tab:red", "ls": "--"})]),
              F.Panel("i (A)", [F.Trace("plant.i", t, rng.normal(size=t.size))],
                      ylim=(-5.0, 5.0))]
    uri = F.time_figure(panels, "t (ms)", title="a title")
    drawn = _axes(_svg(uri))
    fig, axes = _matplotlib_twin(2, True, drawn[0]["xlim"], [d["ylim"] for d in drawn])
    height = fig.get_figheight() * fig.dpi
    for ax, d, panel in zip(axes, drawn, panels):
        x0, y0, x1, y1 = ax.get_window_extent().extents
        assert d["box"] == pytest.approx((x0, height - y1, x1 - x0, y1 - y0), abs=0.005)
        for tr in panel.traces:
            (points,) = d["curves"][tr.label]
            expect = ax.transData.transform(np.column_stack([tr.t, tr.y]))
            expect[:, 1] = height - expect[:, 1]  # SVG y grows downwards
            # 0.005 px: the SVG prints two decimals.
            np.testing.assert_allclose(points, expect, atol=0.0051, rtol=0)


@pytest.mark.parametrize("values", [
    [np.array([0.0, 3.0, -1.5])],                    # plain range
    [np.array([2.0, 2.0, 2.0])],                     # a flat trace: widened by 5 % of 2
    [np.array([0.0, 0.0])],                          # flat at zero: +-0.05
    [np.array([1.0, np.nan, 4.0]), np.array([-7.0])],  # NaN ignored, reference line included
])
def test_autoscale_is_matplotlibs(values):
    fig = Figure()
    ax = fig.subplots()
    for v in values:
        ax.plot(np.arange(len(v)), v)
    ax.autoscale_view()
    assert S.autoscale(values) == pytest.approx(ax.get_ylim(), rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("lim", [(-540.0, 540.0), (-15.35, 315.35), (0.0, 1.0),
                                 (-0.0021, 0.0463), (2.1e-7, 9.8e-7), (1234.5, 98765.0),
                                 (-3.0e7, 4.5e7), (0.99995, 1.00007)])
@pytest.mark.parametrize("n_panels", [1, 3])
def test_ticks_are_matplotlibs(lim, n_panels):
    # matplotlib sizes its tick labels (and so the number of ticks) from the rcParams of the
    # moment it computes them: all of it under the report's settings.
    with plt.rc_context(F._STYLE):
        fig, axes = _matplotlib_twin(n_panels, False, lim, [lim] * n_panels)
        fig.canvas.draw()  # matplotlib fixes its ticks, labels and offset text when drawing
        ax = axes[-1]
        box = ax.get_window_extent()
        for axis, length in ((ax.xaxis, box.width), (ax.yaxis, box.height)):
            lo, hi = axis.get_view_interval()
            drawn = zip(axis.get_majorticklocs(), axis.get_majorticklabels())
            shown = [(loc, label.get_text()) for loc, label in drawn
                     if lo - 1e-10 * (hi - lo) <= loc <= hi + 1e-10 * (hi - lo)]
            offset = axis.get_offset_text().get_text()
            locs, labels, ours = S.ticks(*lim, length, axis.axis_name)
            assert locs == pytest.approx([loc for loc, _ in shown], rel=1e-12, abs=1e-300)
            assert labels == [label for _, label in shown]
            assert ours == offset


def test_a_nan_gap_stays_a_gap():
    t = np.linspace(0.0, 10.0, 301)
    y = np.sin(t)
    y[100:110] = np.nan
    y[200] = np.nan
    uri = F.time_figure([F.Panel("x (um)", [F.Trace("plant.x", t, y)])], "t (ms)")
    (d,) = _axes(_svg(uri))
    pieces = d["curves"]["plant.x"]
    assert len(pieces) == 3, "three finite runs, three polylines"
    ax = S.Axes(*d["box"], xlim=d["xlim"], ylim=d["ylim"], lines=[])
    px, _ = ax.px(t, y)
    left, right = px[99], px[110]
    for p in pieces:
        # No polyline spans the gap: each lies wholly on one side of it.
        assert p[:, 0].max() <= left + 0.01 or p[:, 0].min() >= right - 0.01
    assert sum(len(p) for p in pieces) == np.isfinite(y).sum()


def test_long_traces_get_at_most_two_points_per_pixel_column():
    t = np.linspace(0.0, 300.0, 300_001)
    y = np.sin(t)
    y[123_456] = 40.0
    (d,) = _axes(_svg(F.time_figure([F.Panel("x (um)", [F.Trace("plant.x", t, y)])],
                                    "t (ms)")))
    (points,) = d["curves"]["plant.x"]
    columns = int(np.ceil(d["box"][2]))
    assert columns == 690  # 6.9 in of axes at 100 dpi
    assert len(points) <= 2 * columns + 2
    # The single-sample impact is drawn: its vertex is at the top of the data.
    ax = S.Axes(*d["box"], xlim=d["xlim"], ylim=d["ylim"], lines=[])
    assert points[:, 1].min() == pytest.approx(ax.px([0.0], [40.0])[1][0], abs=0.006)


def test_legend_names_every_curve():
    t = np.linspace(0.0, 1.0, 50)
    panel = F.Panel("x (um)", [F.Trace("plant.x", t, t), F.Trace("plant.y", t, -t)], [
        (0.5, "touchdown clearance", {"color": "tab:orange", "ls": "--"}),
        (-0.5, "", {"color": "tab:orange", "ls": "--"})])   # the lower half: same look
    uri = F.time_figure([panel], "t (ms)")
    assert uri.legend == ("plant.x", "plant.y", "touchdown clearance")
    assert uri.unlabelled == ()
    svg = _svg(uri)
    for text in uri.legend:
        assert f">{text}</text>" in svg
    stray = F.Panel("x (um)", [F.Trace("plant.x", t, t)], [(0.7, "", {"color": "tab:green"})])
    assert F.time_figure([stray], "t (ms)").unlabelled != ()


def test_a_legend_too_wide_for_the_figure_is_reported():
    t = np.linspace(0.0, 1.0, 50)
    panel = F.Panel("x (um)", [F.Trace("a very long run label " * 8, t, t)])
    uri = F.time_figure([panel], "t (ms)")
    assert uri.unlabelled and "legend clipped" in uri.unlabelled[0]


def test_an_unknown_style_is_refused():
    t = np.linspace(0.0, 1.0, 5)
    with pytest.raises(ValueError, match="marker"):
        F.time_figure([F.Panel("x", [F.Trace("a", t, t, {"marker": "o"})])], "t (ms)")


# --- The other figures of the report (log-frequency, x-y, orbits) against matplotlib ---------
#
# Each figure is drawn twice: by the report (SVG written directly) and by matplotlib from the
# same data with the recipe the report used to draw it with (pyplot's axes, semilogx,
# axhline, set_aspect, subplots_adjust). The matplotlib figure is drawn (``canvas.draw``: it
# fixes its limits, the equal-aspect boxes, ticks and labels then) and every axes compared:
# its box, limits, the visible tick labels (major and minor, text and position) and the pixel
# position of every vertex of every labelled curve and of every marker.

def _blocks(svg: str) -> list[dict]:
    """Per axes: limits, scales, frame, each labelled curve's polylines and marker centres,
    and its tick labels ``(position, markup)``."""
    import html

    out = []
    for block in svg.split('<g class="axes"')[1:]:
        head = block[:block.index(">")]
        xlim = tuple(map(float, re.search(r'data-xlim="([^"]+)"', head)[1].split()))
        ylim = tuple(map(float, re.search(r'data-ylim="([^"]+)"', head)[1].split()))
        scale = re.search(r'data-xscale="(\w+)" data-yscale="(\w+)"', head)
        x, y, w, h = map(float, re.search(r'<clipPath id="c\d+"><rect x="([^"]+)" '
                                          r'y="([^"]+)" width="([^"]+)" height="([^"]+)"',
                                          block).groups())
        curves = {}
        for label, body in re.findall(r'<g data-label="([^"]*)">(.*?)</g>', block, flags=re.S):
            lines = [np.array([list(map(float, p.split(","))) for p in pts.split()])
                     for pts in re.findall(r'<polyline points="([^"]+)"', body)]
            marks = [np.array(re.findall(r"M([-\d.]+) ([-\d.]+)", d), dtype=float)
                     for d in re.findall(r'<path class="markers" d="([^"]+)"', body)]
            curves[html.unescape(label)] = dict(lines=lines, markers=marks)
        ticks = {}
        for cls in ("xt", "yt"):
            ticks[cls] = [(float(a), float(b), text) for a, b, text in re.findall(
                rf'<text class="{cls}" x="([^"]+)" y="([^"]+)"[^>]*>(.*?)</text>', block)]
        out.append(dict(xlim=xlim, ylim=ylim, box=(x, y, w, h), curves=curves, ticks=ticks,
                        scales=scale.groups() if scale else ("linear", "linear")))
    return out


def _visible_tick_labels(axis) -> list[tuple[float, str]]:
    """``(data location, text)`` of the major and minor tick labels matplotlib drew."""
    lo, hi = sorted(axis.get_view_interval())
    fwd = np.log10 if axis.get_scale() == "log" else (lambda v: v)
    tol = 1e-10 * (fwd(hi) - fwd(lo))
    out = []
    for locs, labels in ((axis.get_majorticklocs(), axis.get_majorticklabels()),
                         (axis.get_minorticklocs(), axis.get_minorticklabels())):
        out += [(loc, lab.get_text()) for loc, lab in zip(locs, labels)
                if lab.get_text() and fwd(lo) - tol <= fwd(loc) <= fwd(hi) + tol]
    return out


def _assert_same_as_matplotlib(svg: str, fig, xticks=None):
    fig.canvas.draw()
    height = fig.bbox.height
    drawn = _blocks(svg)
    assert len(drawn) == len(fig.axes)
    for k, (d, ax) in enumerate(zip(drawn, fig.axes)):
        x0, y0, x1, y1 = ax.get_window_extent().extents  # after the equal-aspect shrink
        assert d["box"] == pytest.approx((x0, height - y1, x1 - x0, y1 - y0), abs=0.005)
        assert d["scales"] == (ax.get_xscale(), ax.get_yscale())
        assert d["xlim"] == pytest.approx(ax.get_xlim(), rel=1e-12)
        assert d["ylim"] == pytest.approx(ax.get_ylim(), rel=1e-12)
        # Tick labels: the same texts at the same pixel positions (x labels centred on their
        # tick, y labels' baselines 0.36 font sizes below theirs, to the SVG's 0.005 px).
        for axis, cls in ((ax.xaxis, "xt"), (ax.yaxis, "yt")):
            expect = _visible_tick_labels(axis)
            if cls == "xt" and xticks is not None and not xticks[k]:
                expect = []
            got = d["ticks"][cls]
            assert [text for *_, text in got] == [S.tick_label_svg(t) for _, t in expect]
            if cls == "xt":
                at = [ax.transData.transform((loc, ax.get_ylim()[0]))[0] for loc, _ in expect]
                np.testing.assert_allclose([x for x, _, _ in got], at, atol=0.0051)
            else:
                at = [height - ax.transData.transform((ax.get_xlim()[0], loc))[1]
                      for loc, _ in expect]
                np.testing.assert_allclose([y - 0.36 * S.FONT_PT * S.PT for _, y, _ in got],
                                           at, atol=0.0051)
        labelled = [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]
        assert sorted(d["curves"]) == sorted(ln.get_label() for ln in labelled)
        for ln in labelled:
            xy = ln.get_transform().transform(np.column_stack(ln.get_data()).astype(float))
            xy[:, 1] = height - xy[:, 1]
            xy = xy[np.isfinite(xy).all(axis=1)]
            curve = d["curves"][ln.get_label()]
            if ln.get_linestyle() not in ("None", ""):
                # 0.005 px: the SVG prints two decimals.
                np.testing.assert_allclose(np.concatenate(curve["lines"]), xy, atol=0.0051,
                                           rtol=0)
            else:
                assert curve["lines"] == []
            if ln.get_marker() not in ("None", "", None) and len(xy):
                (centres,) = curve["markers"]
                np.testing.assert_allclose(centres, xy, atol=0.0051, rtol=0)
            else:  # no marker, or none at a finite point (a resonance without frequency)
                assert curve["markers"] == []


@pytest.mark.parametrize("lim", [(1.0, 1000.0), (3.2, 480.0), (0.5, 2e4), (20.0, 60.0),
                                 (1e-3, 1e6), (95.0, 105.0), (1e-12, 1e12)])
@pytest.mark.parametrize("axis", ["x", "y"])
def test_log_ticks_are_matplotlibs(lim, axis):
    # (20, 60) labels its minor ticks (less than a decade); (95, 105) has no two ticks of
    # the log locator inside it and falls back to matplotlib's AutoLocator for the minor
    # ticks; (1e-12, 1e12) ticks every few decades and draws no minor tick.
    with plt.rc_context(F._STYLE):
        fig = Figure(figsize=(9.6, 3.8), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.subplots()
        fig.subplots_adjust(left=0.08, right=1.0 - 3.1 / 9.6, bottom=0.14, top=0.9)
        (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
        (ax.set_xlim if axis == "x" else ax.set_ylim)(*lim)
        fig.canvas.draw()
        box = ax.get_window_extent()
        mpl_axis = ax.xaxis if axis == "x" else ax.yaxis
        major, labels, minor, minor_labels = S.log_ticks(
            *lim, box.width if axis == "x" else box.height, axis)
        lo, hi = np.log10(lim)
        tol = 1e-10 * (hi - lo)

        def shown(locs, texts):
            return [(loc, t.get_text()) for loc, t in zip(locs, texts)
                    if lo - tol <= np.log10(loc) <= hi + tol]

        want = shown(mpl_axis.get_majorticklocs(), mpl_axis.get_majorticklabels())
        assert major == pytest.approx([loc for loc, _ in want], rel=1e-12)
        assert labels == [t for _, t in want]
        want = shown(mpl_axis.get_minorticklocs(), mpl_axis.get_minorticklabels())
        assert minor == pytest.approx([loc for loc, _ in want], rel=1e-12)
        assert minor_labels == [t for _, t in want]


@pytest.mark.parametrize("values", [
    [np.array([20.0, 1500.0]), np.array([520.0])],   # the sensitivity sweep's span
    [np.array([3.0, np.nan, 40.0, -1.0, 0.0])],       # NaN and non-positive values ignored
    [np.array([50.0])],                               # one point: the decades around it
    [np.array([100.0, 100.0])],                       # a decade itself: one decade each side
])
def test_log_autoscale_is_matplotlibs(values):
    fig = Figure()
    ax = fig.subplots()
    for v in values:
        ax.semilogx(v, np.arange(len(v)), "o")
    assert S.log_autoscale(values) == pytest.approx(ax.get_xlim(), rel=1e-12)


@pytest.mark.parametrize("label, svg", [
    (r"$\mathdefault{10^{2}}$", '10<tspan dy="-0.45em" font-size="70%">2</tspan>'),
    (r"$\mathdefault{10^{-1}}$", '10<tspan dy="-0.45em" font-size="70%">\u22121</tspan>'),
    (r"$\mathdefault{2\times10^{1}}$",
     '2\u00d710<tspan dy="-0.45em" font-size="70%">1</tspan>'),
    ("0.5", "0.5"), ("\u22125", "\u22125"), ("a<b", "a&lt;b")])
def test_tick_labels_as_svg(label, svg):
    assert S.tick_label_svg(label) == svg


def _sensitivity():
    from cosim.report.flywheel_data import AxisSensitivity

    f = np.geomspace(20.0, 1500.0, 60)
    s = np.abs(1.0 / (1.0 - (f / 520.0) ** 2 + 0.8j * f / 520.0)) * f / 520.0 + 0.3
    fa = np.geomspace(10.0, 3000.0, 301)
    sa = np.abs(1.0 / (1.0 - (fa / 520.0) ** 2 + 0.8j * fa / 520.0)) * fa / 520.0 + 0.3
    k = int(np.argmax(sa))
    return AxisSensitivity(channel=1, axis="x", f_measured=f, s_measured=s,
                           metric_peak=float(s.max()), metric_frequency=float(f[s.argmax()]),
                           f_analytic=fa, s_analytic=sa,
                           analytic_peak=(float(sa[k]), float(fa[k])))


def test_sensitivity_figure_is_matplotlibs():
    from cosim.iso14839 import db
    from cosim.report.flywheel_figures import _LIMIT_STYLES, sensitivity_figure

    a = _sensitivity()
    uri = sensitivity_figure(a)
    assert uri.unlabelled == () and len(uri.legend) == 7
    with plt.rc_context(F._STYLE):
        fig = Figure(figsize=(9.6, 3.8), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.subplots()
        fig.subplots_adjust(left=0.08, right=1.0 - 3.1 / 9.6, bottom=0.14, top=0.9)
        ax.semilogx(a.f_analytic, [db(v) for v in a.s_analytic], "-", label="linearisation "
                    "(sampled loop)")
        peak, f_peak = a.analytic_peak
        ax.semilogx([f_peak], [db(peak)], "D", fillstyle="none",
                    label=f"analytic peak {peak:.3g} at {f_peak:.0f} Hz")
        ax.semilogx(a.f_measured, [db(v) for v in a.s_measured], "o", markersize=3,
                    label="measured (multisine lines)")
        ax.semilogx([a.metric_frequency], [db(a.metric_peak)], "*", markersize=10,
                    label=f"measured peak {a.metric_peak:.3g} at {a.metric_frequency:.0f} Hz")
        lo, hi = ax.get_xlim()
        for k, (limit, style) in enumerate(zip(a.limits, _LIMIT_STYLES)):
            ax.axhline(db(limit), **style, label=uri.legend[4 + k])
        ax.set_ylim(top=max(ax.get_ylim()[1], db(a.limits[-1]) + 3.0))
        ax.set_xlim(lo, hi)
        _assert_same_as_matplotlib(_svg(uri), fig)
    svg = _svg(uri)
    for text in ("zone A", "zone B", "zone C", "zone D", "frequency (Hz)", "|S| (dB)"):
        assert f">{text}</text>" in svg


def test_orbit_figure_is_matplotlibs():
    t = np.linspace(0.0, 0.2, 3000)
    x = 12.0 * np.cos(2 * np.pi * 83 * t) + 3.0
    y = 9.0 * np.sin(2 * np.pi * 83 * t) - 1.0
    uri = F.orbit_figure(x, y, 200.0, 500.0, "x-y orbit at 5000 r/min")
    assert uri.legend == ("orbit", "touchdown clearance", "air gap", "orbit")
    xs, ys = x[-F.MAX_POINTS:], y[-F.MAX_POINTS:]
    phi = np.linspace(0.0, 2.0 * np.pi, 361)
    with plt.rc_context(F._STYLE):
        fig = Figure(figsize=(9.0, 4.6), dpi=100)
        FigureCanvasAgg(fig)
        axes = fig.subplots(1, 2)
        fig.subplots_adjust(left=0.09, right=0.98, bottom=0.12, top=0.86, wspace=0.3)
        for ax, full in zip(axes, (True, False)):
            ax.plot(xs, ys, label="orbit")
            if full:
                ax.plot(200.0 * np.cos(phi), 200.0 * np.sin(phi), "--",
                        label="touchdown clearance")
                ax.plot(500.0 * np.cos(phi), 500.0 * np.sin(phi), ":", label="air gap")
            else:
                half = 0.55 * max(np.ptp(xs), np.ptp(ys))
                cx, cy = 0.5 * (xs.max() + xs.min()), 0.5 * (ys.max() + ys.min())
                ax.set_xlim(cx - half, cx + half)
                ax.set_ylim(cy - half, cy + half)
            ax.set_aspect("equal", adjustable="box")
        _assert_same_as_matplotlib(_svg(uri), fig)
        # Equal aspect: one um is as many pixels across as up.
        for d in _blocks(_svg(uri)):
            (xa, xb), (ya, yb), (_, _, w, h) = d["xlim"], d["ylim"], d["box"]
            assert w / (xb - xa) == pytest.approx(h / (yb - ya), rel=1e-12)


def test_xy_figure_is_matplotlibs():
    dm = np.linspace(0.0, 55.0, 120)
    lines = [(f"eq (9), ratio {r}", dm, r * dm * np.exp(-dm / 15.0), {"color": f"C{k}"})
             for k, r in enumerate((0.5, 1.0, 2.0))]
    pts = np.array([5.0, 10.0, 20.0, 40.0])
    series = [("simulated", pts, pts * np.exp(-pts / 15.0), {"color": "C0", "marker": "o"}),
              ("kp sweep, simulated:\nkp = 4000..6400 A/m", np.array([20.0, 20.0, 20.0]),
               np.array([1.1, np.nan, 2.3]),  # a point without a value is not drawn
               {"color": "k", "marker": "D", "markersize": 5, "fillstyle": "none"}),
              ("kp sweep: eq (9) at\neach point's own kp", np.array([20.0, 20.0]),
               np.array([1.2, 2.2]), {"color": "k", "marker": "_", "markersize": 12})]
    uri = F.xy_figure(series, "magnet thickness dm (mm)", "stiffness K (MN/m)", "a title",
                      lines)
    assert uri.unlabelled == ()
    assert uri.legend == tuple(label for label, *_ in lines + series)
    with plt.rc_context(F._STYLE):
        fig = Figure(figsize=(9.6, 4.6), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.subplots()
        F._margins(fig, 9.6, 4.6, top=0.4)
        fig.subplots_adjust(right=1.0 - 3.3 / 9.6)
        for label, x, y, style in lines:
            ax.plot(x, y, label=label, **style)
        for label, x, y, style in series:
            style = dict(style)
            ax.plot(x, y, linestyle="none", marker=style.pop("marker"), label=label, **style)
        _assert_same_as_matplotlib(_svg(uri), fig)


def test_side_by_side_boxes_are_matplotlibs():
    # The track figure's layout: two axes, wspace 0.3 (no equal aspect).
    fig = Figure(figsize=(10.0, 4.4), dpi=100)
    axes = fig.subplots(1, 2)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.30, top=0.88, wspace=0.3)
    for box, ax in zip(S.grid_boxes(10.0, 4.4, 0.08, 0.98, 0.30, 0.88, 2, wspace=0.3), axes):
        x0, y0, x1, y1 = ax.get_window_extent().extents
        assert box == pytest.approx((x0, 440.0 - y1, x1 - x0, y1 - y0), abs=1e-9)


def test_report_pages_do_not_need_pyplot():
    # A row drawing its page and the index import the SVG writer, never pyplot or mplot3d
    # (0.25 s and 0.09 s of a fresh process): checked in a fresh interpreter.
    import subprocess
    import sys

    code = ("import sys, numpy as np\n"
            "import cosim.report.warm\n"
            "from cosim.report import figures as F\n"
            "from cosim.report.flywheel_figures import sensitivity_figure\n"
            "from cosim.report.flywheel_data import AxisSensitivity\n"
            "f = np.geomspace(20, 1500, 50)\n"
            "sensitivity_figure(AxisSensitivity(1, 'x', f, 1 + f / 1e3, 2.5, 1500.0))\n"
            "F.orbit_figure(np.cos(f), np.sin(f), 200.0, 500.0, 'orbit')\n"
            "F.xy_figure([('p', f, f, {'color': 'C1'})], 'x', 'y', 't')\n"
            "bad = [m for m in ('matplotlib.pyplot', 'mpl_toolkits.mplot3d', "
            "'matplotlib.figure') if m in sys.modules]\n"
            "print(bad)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == "[]", done.stdout + done.stderr


def test_campbell_figure_is_matplotlibs():
    from cosim.report import flywheel_data as D
    from cosim.report.display import RPM_PER_RAD_S
    from cosim.report.flywheel_figures import _MODE_STYLES, campbell_figure

    speeds = np.linspace(0.0, 2000.0, 41)
    lines = {("cylindrical", 1): (speeds, 90.0 + 0.02 * speeds),
             ("cylindrical", -1): (speeds, 90.0 - 0.015 * speeds),
             ("conical", 1): (speeds[5:], 150.0 + 0.05 * speeds[5:])}
    data = D.CampbellData(speeds, lines, {("cylindrical", 1): 624.8},
                          [D.RunupPeak("translation", 630.0, 99.0, 4e-5),
                           D.RunupPeak("tilt", 1700.0, None, None)])  # no frequency: no star
    uri = campbell_figure(data)
    assert uri.unlabelled == () and len(uri.legend) == 7
    with plt.rc_context(F._STYLE):
        fig = Figure(figsize=(9.6, 4.6), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.subplots()
        fig.subplots_adjust(left=0.08, right=1.0 - 3.1 / 9.6, bottom=0.12, top=0.9)
        names = iter(uri.legend)
        for key, (om, f) in lines.items():
            ax.plot(om * RPM_PER_RAD_S, f, label=next(names), **_MODE_STYLES[key])
        ax.plot([0.0, 2000.0 * RPM_PER_RAD_S], [0.0, 2000.0 / (2 * np.pi)], "-",
                label=next(names))
        ax.plot([624.8 * RPM_PER_RAD_S], [624.8 / (2 * np.pi)], "s", label=next(names))
        ax.plot([630.0 * RPM_PER_RAD_S], [99.0], "*", label=next(names))
        ax.plot([1700.0 * RPM_PER_RAD_S], [np.nan], "*", label=next(names))
        ax.set_xlim(0.0, 2000.0 * RPM_PER_RAD_S)
        ax.set_ylim(bottom=0.0)
        _assert_same_as_matplotlib(_svg(uri), fig)


def test_bearing_orbits_figure_is_matplotlibs():
    from cosim.iso14839 import VIBRATION_LIMITS
    from cosim.report.flywheel_figures import orbits_figure
    from cosim.report.flywheel_orbits import BearingOrbit

    t = np.linspace(0.0, 1.0, 5001)  # more than MAX_POINTS: every third sample drawn
    orbits = [BearingOrbit(end, "sensor plane", ("plant.xa", "plant.ya"),
                           a * np.cos(40 * t) + 2e-6, a * np.sin(40 * t), 250e-6, "scenario")
              for end, a in (("A", 60e-6), ("B", 95e-6))]
    uri = orbits_figure(orbits)
    assert uri.unlabelled == () and len(uri.legend) == 10
    phi = np.linspace(0.0, 2.0 * np.pi, 361)
    with plt.rc_context(F._STYLE):
        fig = Figure(figsize=(10.4, 5.4), dpi=100)
        FigureCanvasAgg(fig)
        axes = fig.subplots(1, 2)
        fig.subplots_adjust(left=0.08, right=0.98, bottom=0.3, top=0.9, wspace=0.3)
        names = iter(uri.legend)
        for ax, o in zip(axes, orbits):
            ax.plot(o.x[::3] * 1e6, o.y[::3] * 1e6, label=next(names))
            for r in (1.0,) + tuple(VIBRATION_LIMITS):
                ax.plot(r * 250.0 * np.cos(phi), r * 250.0 * np.sin(phi), label=next(names))
            ax.set_aspect("equal", adjustable="box")
            ax.set_xlim(-275.0, 275.0)
            ax.set_ylim(-275.0, 275.0)
        _assert_same_as_matplotlib(_svg(uri), fig)


def test_rows_forked_after_the_font_was_opened_read_their_own_glyphs():
    """The fork server's warm-up opens the font (text widths of its figures); two rows forked
    from it measure glyphs at the same time. Each child must read its own copy of the file:
    sharing the parent's file offset made FreeType fail ("invalid outline", "too many hints")
    or return a wrong advance. Every glyph of the font's first pages, measured three times in
    two children at once, equals a font opened afresh."""
    import os

    from matplotlib import font_manager
    from matplotlib.ft2font import FT2Font

    S.text_width("warm-up", 10.0)            # the font opened before the fork
    path = font_manager.findfont("DejaVu Sans")
    fresh = FT2Font(path)
    fresh.set_size(100.0, 72.0)
    chars = [c for c in range(0x20, 0x2000) if fresh.get_char_index(c)]
    want = {c: fresh.load_char(c).linearHoriAdvance for c in chars}
    children = []
    for _ in range(2):
        pid = os.fork()
        if pid == 0:   # the child's verdict is its exit status: 0 right, 1 wrong, 2 an error
            code = 2
            try:
                wrong = sum(S._font(path).load_char(c).linearHoriAdvance != want[c]
                            for _ in range(3) for c in chars)
                code = 1 if wrong else 0
            finally:
                os._exit(code)
        children.append(pid)
    statuses = [os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]) for pid in children]
    assert statuses == [0, 0]
