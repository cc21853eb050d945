"""One browser's page: a Bokeh document generated from the running runtime's console layout.

Above the tabs: the status (state, step, simulated time, real-time factor, lateness, overruns,
the robot link, the connection to the runtime) and, in a fault, a banner with its reason.

* **Operation**: the operator stop, arm / start / disarm / reset-fault, every switch of the layout
  (its positions and the safe one an operator stop sets), the named modes (active ones marked)
  and the event log (every change, fault and state change with its step, newest first);
* **Parameters**: a panel per group and per joint of the layout (then the other groups the
  runtime lists): value, unit, bounds and description of each parameter; the tunable ones are
  edited in place and sent as one batch by the panel's Apply, which shows the step from which the
  runtime applied it, or its reasons for refusing;
* **Scopes**: one plot per scope, new points sent 20 times a second as min/max envelopes of a
  multiple of 10 steps with their mean (nothing hidden), time in simulated seconds on one axis
  for all; Pause freezes them, and zooming a paused scope redraws them all from every step of the last 30 s;
* **Diagram**: the Master's picture (``zerog draw``), with the values of its signals on hover.

``ConsolePage.update`` runs every ``REFRESH_MS`` in the session; it reads the shared
``RuntimeLink`` and rebuilds the page when the link has connected to a new run.
"""

from __future__ import annotations

import html
import math
from concurrent.futures import Future
from functools import partial
from typing import Any, cast

import numpy as np
from bokeh.layouts import column, row
from bokeh.models import ColumnDataSource, Range1d, TabPanel, Tabs
from bokeh.models.widgets import Button, Div, RadioButtonGroup, Select, TextInput, Toggle
from bokeh.palettes import Category10_10
from bokeh.plotting import figure

from zerog_fmu.runtime.console_client import ConsoleError, Refused, parse_value
from zerog_fmu.webconsole.backend import LIVE_BUCKET, RuntimeLink, Scope
from zerog_fmu.webconsole.envelope import Envelope, coarser, complete_points

REFRESH_MS = 50  # the session's refresh: 20 a second (what a browser draws of them is its own)
SLOW_EVERY = 10  # parameter values, switches, modes and events: every 10th refresh
WINDOWS = {"2 s": 2.0, "5 s": 5.0, "10 s": 10.0, "30 s": 30.0}
DETAIL_POINTS = 1500  # points of a paused scope's zoomed detail
# Points of a live scope across its window, at most: about one per two pixels of a plot (the
# envelope hides nothing). The browser draws every point of every plot at every refresh, in
# software on a machine without a GPU: the 10 s window at the live envelope's own 10 steps a
# point was 1000 points a band and a line, 60 of each on the emulation's page.
LIVE_POINTS = 400
EVENTS_SHOWN = 300
STATE_COLOURS = {"running": "#1a7f37", "armed": "#9a6700", "configured": "#57606a", "fault": "#cf222e"}


def format_value(value: Any) -> str:
    """A parameter value as it is edited: ``120``, ``0.25``, ``1, 2, 3`` (a vector, row-major)."""
    if isinstance(value, list):
        flat = np.asarray(value, float).reshape(-1)
        return ", ".join(format_value(float(v)) for v in flat)
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return f"{value:.10g}" if isinstance(value, float) else str(value)


def _bounds(p: dict) -> str:
    lo, hi = p.get("min"), p.get("max")
    if lo is None and hi is None:
        return ""
    fmt = lambda b, inf: inf if b is None else format_value(b)  # noqa: E731
    return f"[{fmt(lo, '-inf')}, {fmt(hi, 'inf')}]"


class Panel:
    """The parameters of one group, edited together and applied as one batch."""

    def __init__(self, page: ConsolePage, name: str, title: str, params: list[dict]):
        self.page, self.name, self.title = page, name, title
        self.inputs: dict[str, TextInput] = {}
        self.shown: dict[str, str] = {}  # the value each input showed last (what "edited" is relative to)
        rows: list[Any] = [Div(text=f"<b>{html.escape(title)}</b>", styles={"font-size": "1.1em"})]
        for p in params:
            text = format_value(p["value"])
            box = TextInput(
                value=text,
                width=220,
                disabled=not p["tunable"],
                name=f"param-{p['name']}",
                title="",
            )
            self.inputs[p["name"]] = box
            self.shown[p["name"]] = text
            label = Div(text=f"<code>{html.escape(p['name'])}</code>", width=300)
            info = Div(
                text=(
                    f"{html.escape(p.get('unit') or '')} <span style='color:#57606a'>{_bounds(p)}</span> "
                    f"{html.escape(p.get('description') or '')}" + ("" if p["tunable"] else " <i>(fixed)</i>")
                ),
                width=520,
            )
            rows.append(row(label, box, info))
        self.apply = Button(label="Apply", button_type="primary", width=120, name=f"apply-{name}")
        self.revert = Button(label="Revert", width=120, name=f"revert-{name}")
        self.result = Div(text="", width=700, name=f"ack-{name}")
        self.apply.on_click(self.send)
        self.revert.on_click(self.undo)
        rows.append(row(self.apply, self.revert, self.result))
        self.layout = column(*rows)

    def edited(self) -> dict[str, Any]:
        return {
            n: parse_value(box.value.strip())
            for n, box in self.inputs.items()
            if not box.disabled and box.value.strip() != self.shown[n]
        }

    def send(self) -> None:
        values = self.edited()
        if not values:
            self.result.text = "nothing edited"
            return
        self.apply.disabled = True
        self.result.text = f"sending {len(values)} change(s)..."
        self.page.request("set", {"values": values}, self.acknowledged)

    def acknowledged(self, reply: dict | None, error: str | None) -> None:
        self.apply.disabled = False
        if reply is None:
            self.result.text = f"<span style='color:#cf222e'>refused: {html.escape(error or '')}</span>"
            return
        n = len(reply.get("changes") or [])
        self.result.text = (
            f"<span style='color:#1a7f37' class='ack-step' data-step='{reply['step']}'>acknowledged: "
            f"applied from step {reply['step']} ({n} change{'s' if n != 1 else ''})</span>"
        )
        for c in reply.get("changes") or []:
            if c["name"] in self.inputs:
                self.show(c["name"], c["new"], force=True)

    def undo(self) -> None:
        for n, box in self.inputs.items():
            box.value = self.shown[n]
        self.result.text = ""

    def show(self, name: str, value: Any, force: bool = False) -> None:
        """The runtime's current value, unless the operator is editing this input."""
        text = format_value(value)
        box = self.inputs[name]
        if force or box.value.strip() == self.shown[name]:
            if box.value != text:
                box.value = text
            self.shown[name] = text


def scope_columns(scope: Scope) -> list[tuple[str, str, str]]:
    """Per element of ``scope``, its (min, max, mean) column names in the page's source."""
    k = scope.key
    return [(f"{k}:lo{j}", f"{k}:hi{j}", f"{k}:m{j}") for j in range(len(scope.columns))]


class ScopePlot:
    """One scope's figure: a band (min to max) and a mean line per element, drawn from its columns
    (``scope_columns``) of the page's one source, on the page's one time axis.

    The legend's entries are keys of their own, lines on ``keys`` (a source that never changes),
    whose visibility the band and the line follow (a server callback). A Bokeh legend redraws
    its entries whenever a model its items refer to changes, its renderers' source included:
    on the streaming source, every legend of the page rebuilt its entries at every refresh, a
    third of the browser's time (profiled)."""

    def __init__(self, scope: Scope, source: ColumnDataSource, x: Range1d, keys: ColumnDataSource):
        unit = f" [{scope.unit}]" if scope.unit else ""
        fig = figure(
            title=scope.title,
            height=240,
            sizing_mode="stretch_width",
            x_range=x,
            x_axis_label="time [s]",
            y_axis_label=f"{scope.title}{unit}",
            tools="xwheel_zoom,xpan,box_zoom,reset,save",
            active_scroll="xwheel_zoom",
            name=f"figure-{scope.key}",
            output_backend="canvas",
        )
        for j, (label, (lo, hi, m)) in enumerate(zip(scope.labels, scope_columns(scope))):
            colour = Category10_10[j % 10]
            band = fig.varea(x="t", y1=lo, y2=hi, source=source, fill_color=colour, fill_alpha=0.25)
            mean = fig.line(x="t", y=m, source=source, line_color=colour)
            key = fig.line(x="t", y="y", source=keys, line_color=colour, legend_label=label)
            key.on_change("visible", partial(_follow, (band, mean)))
        fig.legend.click_policy = "hide"
        fig.legend.label_text_font_size = "8pt"
        fig.legend.spacing = 0
        fig.add_layout(fig.legend[0], "right")
        self.figure = fig


def _follow(renderers: tuple[Any, ...], attr: str, old: bool, new: bool) -> None:
    for r in renderers:
        r.visible = new


class ScopeStream:
    """Every scope's envelope points in one ColumnDataSource (``"scopes"``: ``t``, ``n`` and each
    scope's columns) on one time axis, streamed from the link: one stream message and one range
    change a refresh, whatever the number of scopes. A Bokeh server message costs time in
    proportion to the page's models (about 1200 on the emulation's page: 4.4 ms a message,
    measured); a source and a range per scope made 27 messages a refresh, 130 ms, under 4
    refreshes a second."""

    def __init__(self, page: ConsolePage, scopes: list[Scope], h: float):
        self.page, self.h = page, h
        self.index = np.concatenate([s.index for s in scopes]) if scopes else np.zeros(0, np.intp)
        self.cols = self.index - 1  # into the live envelope's columns
        self.columns = [names for s in scopes for names in scope_columns(s)]  # in the order of ``cols``
        data: dict[str, Any] = {"t": np.zeros(0), "n": np.zeros(0, np.int64)}
        for names in self.columns:
            data.update((name, np.zeros(0)) for name in names)
        self.source = ColumnDataSource(data, name="scopes")
        self.x = Range1d(start=0, end=page.window_s, name="scopes-time")
        keys = ColumnDataSource({"t": [], "y": []}, name="scope-keys")
        self.plots = [ScopePlot(s, self.source, self.x, keys) for s in scopes]
        self.cursor = 0  # live envelope points streamed so far
        self.latest_t = 0.0
        self.zoomed = False
        self.x.on_change("start", self._moved)
        self.x.on_change("end", self._moved)
        self._setting = False

    def bucket(self) -> int:
        """Steps a live point: the live envelope's LIVE_BUCKET times what keeps the window within
        LIVE_POINTS points."""
        return LIVE_BUCKET * max(1, math.ceil(self.page.window_s / (LIVE_BUCKET * self.h) / LIVE_POINTS))

    def points(self) -> int:
        return max(2, int(self.page.window_s / (self.bucket() * self.h)))

    def _data(self, env: Envelope, bucket: int, cols: Any) -> dict[str, Any]:
        """The source's columns from ``env``'s columns ``cols`` (one per scope element, in order)."""
        d: dict[str, Any] = {"t": (env.steps + (bucket - 1) / 2) * self.h, "n": env.count}
        for c, names in zip(cols, self.columns):
            for name, values in zip(names, (env.lo, env.hi, env.mean)):
                d[name] = np.ascontiguousarray(values[:, c])
        return d

    def stream(self, link: RuntimeLink) -> None:
        bucket = self.bucket()
        per = bucket // LIVE_BUCKET  # live envelope points a point
        with link.lock:
            count, env = link.live.since(self.cursor)
        reload = self.cursor == 0 or count - self.cursor > self.points() * per  # first, or after a pause
        if reload:
            with link.lock:
                count, env = link.live.since(max(0, count - self.points() * per))
        whole = complete_points(env, LIVE_BUCKET, bucket)
        shown = coarser(env.head(whole), bucket)
        if reload:
            self.source.data = self._data(shown, bucket, self.cols)
        elif len(shown):
            self.source.stream(self._data(shown, bucket, self.cols), rollover=self.points())
        self.cursor = count - (len(env) - whole)
        if len(shown):
            self.latest_t = float((shown.steps[-1] + bucket) * self.h)
        self._set_range(self.latest_t - self.page.window_s, max(self.latest_t, self.page.window_s * 0.05))

    def _set_range(self, start: float, end: float) -> None:
        self._setting = True
        try:
            if self.x.start != start or self.x.end != end:
                self.x.update(start=start, end=end)
        finally:
            self._setting = False

    def _moved(self, attr, old, new) -> None:
        if not self._setting and self.page.paused:
            self.zoomed = True  # redrawn from every step at the next refresh

    def detail(self, link: RuntimeLink) -> None:
        self.zoomed = False
        start, end = cast(float, self.x.start), cast(float, self.x.end)  # a numeric axis
        env, bucket = link.detail(float(start), float(end), DETAIL_POINTS, self.index)
        self.source.data = self._data(env, bucket if len(env) else 1, range(len(self.index)))
        self.cursor = -1  # resuming reloads the live window

    def resume(self) -> None:
        self.cursor = 0


class ConsolePage:
    """The document of one browser session."""

    def __init__(self, doc, link: RuntimeLink, picture_url: str | None, picture_note: str, who: str):
        self.doc, self.link = doc, link
        self.picture_url, self.picture_note, self.who = picture_url, picture_note, who
        self.epoch = -1
        self.window_s = 10.0
        self.paused = False
        self.ticks = 0
        self.pending: list[tuple[Future, Any]] = []
        self._status_text = ""
        self.panels: list[Panel] = []
        self.scopes: ScopeStream | None = None
        self.switch_widgets: dict[str, RadioButtonGroup] = {}
        self.switch_results: dict[str, Div] = {}
        self.mode_buttons: dict[str, Button] = {}
        self.showing_run = False
        self._events_shown, self._last_seq = -1, -1

    # --- building ---------------------------------------------------------------------------------------
    def start(self) -> None:
        self.doc.title = "zerog console"
        self.build()
        self.doc.add_periodic_callback(self.update, REFRESH_MS)

    def build(self) -> None:
        link = self.link
        with link.lock:
            self.epoch = link.epoch
            connected = link.connected
            layout, groups = link.layout, list(link.groups)
            switches, modes = dict(link.switches), dict(link.modes)
            scopes, h = list(link.scopes), link.step_s
            system = link.hello.get("system", "")
        self.status = Div(text="", sizing_mode="stretch_width", name="status")
        self.banner = Div(text="", sizing_mode="stretch_width", name="fault-banner", visible=False)
        self.doc.clear()
        self.panels, self.scopes = [], None
        self.showing_run = connected
        if not connected:
            self.switch_widgets, self.mode_buttons = {}, {}
            self.events = Div(text="")
            self.doc.add_root(column(self.status, self.banner, sizing_mode="stretch_width"))
            self._refresh_status()
            return
        title = (layout or {}).get("description") or system
        head = Div(text=f"<h2 style='margin:4px 0'>{html.escape(title)}</h2>", name="title")
        tabs = self._lazy_tabs(
            "tabs",
            [
                ("Operation", lambda: self._operation(switches, modes)),
                ("Parameters", lambda: self._parameters(groups)),
                ("Scopes", lambda: self._scopes(scopes, h)),
                ("Diagram", self._diagram),
            ],
        )
        self.doc.add_root(column(head, self.status, self.banner, tabs, sizing_mode="stretch_width"))
        self._refresh_status()
        self._refresh_slow()

    @staticmethod
    def _lazy_tabs(name: str, entries: list[tuple[str, Any]]) -> Tabs:
        """Tabs whose content is made when it is first shown: a Master's hundreds of parameters
        and its scopes' plots would make the page take seconds to build and to load."""
        panels = [
            TabPanel(child=make() if i == 0 else Div(text="..."), title=title)
            for i, (title, make) in enumerate(entries)
        ]
        built = {0}
        tabs = Tabs(tabs=panels, name=name)

        def shown(attr, old, new) -> None:
            if new not in built:  # a new TabPanel: BokehJS redraws a Tabs when its list changes
                built.add(new)
                panels[new] = TabPanel(child=entries[new][1](), title=entries[new][0])
                tabs.tabs = list(panels)

        tabs.on_change("active", shown)
        return tabs

    def _operation(self, switches: dict, modes: dict):
        stop = Button(label="STOP", button_type="danger", width=160, height=60, name="command-stop")
        stop.on_click(lambda: self._command("stop"))
        buttons = [stop]
        for name, label in (
            ("arm", "Arm"),
            ("start", "Start"),
            ("disarm", "Disarm"),
            ("reset", "Reset fault"),
        ):
            b = Button(label=label, width=120, height=60, name=f"command-{name}")
            b.on_click(lambda name=name: self._command(name))
            buttons.append(b)
        self.command_result = Div(text="", width=600, name="command-result")
        self.switch_widgets, self.switch_results = {}, {}
        rows: list[Any] = []
        for key, sw in switches.items():
            labels = list(sw["positions"])
            widget = RadioButtonGroup(labels=labels, active=None, width=160, name=f"switch-{key}")
            widget.on_change("active", partial(self._switch_changed, key))
            self.switch_widgets[key] = widget
            safe = next((p for p, v in sw["positions"].items() if v == sw.get("safe")), None)
            note = f"safe: {safe}" if safe is not None else "no safe position"
            result = Div(text="", width=400, name=f"switch-result-{key}")
            self.switch_results[key] = result
            rows.append(
                row(
                    Div(text=f"<b>{html.escape(sw['label'])}</b>", width=200),
                    widget,
                    Div(
                        text=f"<span style='color:#57606a'>{note}; <code>{html.escape(sw['parameter'])}</code></span>",
                        width=360,
                    ),
                    result,
                )
            )
        self.mode_buttons = {}
        mode_row = []
        for name, m in modes.items():
            b = Button(label=name, width=160, name=f"mode-{name}")
            b.on_click(lambda name=name: self._mode(name))
            self.mode_buttons[name] = b
            described = Div(text=f"<small>{html.escape(m.get('description') or '')}</small>", width=160)
            mode_row.append(column(b, described))
        self.mode_result = Div(text="", width=600, name="mode-result")
        self.events = Div(text="", sizing_mode="stretch_width", name="events")
        parts = [row(*buttons), self.command_result, Div(text="<h3>Switches</h3>"), *rows]
        if mode_row:
            parts += [Div(text="<h3>Modes</h3>"), row(*mode_row), self.mode_result]
        parts += [Div(text="<h3>Events</h3>"), self.events]
        return column(*parts, sizing_mode="stretch_width")

    def _parameters(self, groups: list[dict]):
        with self.link.lock:
            names = {p.get("group") or "" for p in self.link.parameters}
        shown = [g for g in groups if g["name"] in names]
        if not shown:
            return Div(text="This run has no parameters.")
        return self._lazy_tabs(
            "panels", [(g.get("title") or g["name"], lambda g=g: self._panel(g)) for g in shown]
        )

    def _panel(self, group: dict):
        """A group's panel, with the parameters' values as they are now."""
        with self.link.lock:
            members = [p for p in self.link.parameters if (p.get("group") or "") == group["name"]]
        panel = Panel(self, group["name"], group.get("title") or group["name"], members)
        self.panels.append(panel)
        return panel.layout

    def _scopes(self, scopes: list[Scope], h: float):
        self.scopes = ScopeStream(self, scopes, h)
        self.pause = Toggle(label="Pause", width=120, name="pause")
        self.pause.on_change("active", lambda attr, old, new: self._pause(new))
        options: list[Any] = list(WINDOWS)
        window = Select(value="10 s", options=options, width=100, name="window")
        window.on_change("value", lambda attr, old, new: self._window(new))
        hint = Div(
            text="<span style='color:#57606a'>bands: min to max over 10 steps; lines: their mean. "
            "Pause, then zoom (wheel, box) to see every step of the last 30 s.</span>"
        )
        return column(
            row(self.pause, window, hint), *[p.figure for p in self.scopes.plots], sizing_mode="stretch_width"
        )

    def _diagram(self):
        if self.picture_url is None:
            return Div(text=f"<p>{html.escape(self.picture_note)}</p>", name="diagram")
        return Div(
            text=f"<iframe src='{self.picture_url}' style='width:100%;height:78vh;border:1px solid #d0d7de'></iframe>",
            sizing_mode="stretch_width",
            name="diagram",
        )

    # --- actions ------------------------------------------------------------------------------------------
    def request(self, op: str, fields: dict, then) -> None:
        """Send through the shared link; ``then(reply, None)`` or ``then(None, reason)`` later."""
        self.link.log(f"web console: {self.who}: {op} {fields}")
        self.pending.append((self.link.submit(op, **fields), then))

    def _command(self, name: str) -> None:
        self.command_result.text = f"{name}..."

        def done(reply, error):
            if reply is None:
                self.command_result.text = (
                    f"<span style='color:#cf222e'>{name} refused: {html.escape(error)}</span>"
                )
            else:
                self.command_result.text = (
                    f"<span class='ack-step' data-step='{reply['step']}'>{name}: "
                    f"{html.escape(reply.get('message') or 'done')} (step {reply['step']})</span>"
                )

        self.request("command", {"name": name}, done)

    def _switch_changed(self, key: str, attr: str, old: int | None, new: int | None) -> None:
        self._switch(key, new)

    def _switch(self, key: str, index: int | None) -> None:
        if self._updating or index is None:
            return
        position = self.switch_widgets[key].labels[index]
        result = self.switch_results[key]
        result.text = f"{position}..."

        def done(reply, error):
            if reply is None:
                result.text = f"<span style='color:#cf222e'>refused: {html.escape(error)}</span>"
            else:
                result.text = f"<span class='ack-step' data-step='{reply['step']}'>{position} from step {reply['step']}</span>"

        self.request("mode", {"name": key, "position": position}, done)

    def _mode(self, name: str) -> None:
        def done(reply, error):
            if reply is None:
                self.mode_result.text = (
                    f"<span style='color:#cf222e'>{name} refused: {html.escape(error)}</span>"
                )
            else:
                self.mode_result.text = f"<span class='ack-step' data-step='{reply['step']}'>mode {name} from step {reply['step']}</span>"

        self.request("mode", {"name": name}, done)

    def _pause(self, paused: bool) -> None:
        self.paused = paused
        self.pause.label = "Resume" if paused else "Pause"
        if not paused and self.scopes:
            self.scopes.resume()

    def _window(self, label: str) -> None:
        self.window_s = WINDOWS[label]
        if self.scopes:
            self.scopes.resume()

    # --- the refresh --------------------------------------------------------------------------------------
    _updating = False

    def update(self) -> None:
        if self.link.epoch != self.epoch or (not self.link.connected and self.showing_run):
            self.build()
            return
        self._finish_requests()
        self._refresh_status()
        if self.scopes and not self.paused:
            self.scopes.stream(self.link)
        elif self.scopes and self.scopes.zoomed:
            self.scopes.detail(self.link)
        self.ticks += 1
        if self.ticks % SLOW_EVERY == 0:
            self._refresh_slow()

    def _finish_requests(self) -> None:
        still = []
        for fut, then in self.pending:
            if not fut.done():
                still.append((fut, then))
                continue
            try:
                reply, error = fut.result(), None
            except Refused as e:
                refusals = e.reply.get("refusals") or [str(e)]
                reply, error = None, "; ".join(refusals)
            except ConsoleError as e:
                reply, error = None, str(e)
            then(reply, error)
        self.pending = still

    def _refresh_status(self) -> None:
        link = self.link
        with link.lock:
            st, connected, text, rtf = dict(link.status), link.connected, link.link_text, link.rtf
        state = st.get("state", "?") if connected else "no runtime"
        colour = STATE_COLOURS.get(state, "#57606a")
        lat = st.get("lateness_us") or {}
        over = st.get("overruns") or {}
        io_link = st.get("link") or {}
        io_text = ", ".join(f"{k} {v}" for k, v in io_link.items()) or "-"
        fields = [
            f"<b style='color:{colour}' class='state'>{html.escape(state.upper())}</b>",
            f"step <b class='step'>{st.get('step', '-')}</b>",
            f"t = {st.get('time', 0.0):.3f} s",
            f"real-time factor {rtf:.3f}" if rtf is not None and math.isfinite(rtf) else "real-time factor -",
            "lateness p99 {:.0f} / p99.9 {:.0f} / max {:.0f} us".format(
                lat.get("p99", 0.0), lat.get("p99.9", 0.0), lat.get("max", 0.0)
            ),
            f"overruns {over.get('total', 0)} (worst streak {over.get('worst_streak', 0)})",
            f"robot link: {html.escape(io_text)}",
            f"<span style='color:{'#1a7f37' if connected else '#cf222e'}'>{html.escape(text)}</span>",
        ]
        status = " &nbsp;|&nbsp; ".join(fields)
        if status != self._status_text:
            self._status_text = status
            self.status.text = f"<div style='font-family:monospace;padding:4px'>{status}</div>"
        fault = st.get("fault") if connected else None
        shown = bool(fault) or state == "fault"
        if shown:
            reason = fault or "; ".join(st.get("faults", [])[-1:]) or "fault"
            text = (
                "<div style='background:#cf222e;color:white;padding:8px;font-size:1.2em' class='fault'>"
                f"FAULT: {html.escape(reason)} &mdash; valves at zero; Reset fault, then Start</div>"
            )
            if self.banner.text != text:
                self.banner.text = text
        if self.banner.visible != shown:
            self.banner.visible = shown

    def _refresh_slow(self) -> None:
        link = self.link
        with link.lock:
            params = {p["name"]: p["value"] for p in link.parameters}
            switches, modes = dict(link.switches), dict(link.modes)
            events = list(link.events)[-EVENTS_SHOWN:]
        for panel in self.panels:
            for name in panel.inputs:
                if name in params:
                    panel.show(name, params[name])
        self._updating = True
        try:
            for key, widget in self.switch_widgets.items():
                pos = (switches.get(key) or {}).get("position")
                active = widget.labels.index(pos) if pos in widget.labels else None
                if widget.active != active:
                    widget.active = active
        finally:
            self._updating = False
        for name, b in self.mode_buttons.items():
            kind: Any = "success" if (modes.get(name) or {}).get("active") else "default"
            if b.button_type != kind:
                b.button_type = kind
        if len(events) != self._events_shown or (events and events[-1]["seq"] != self._last_seq):
            self._events_shown, self._last_seq = len(events), events[-1]["seq"] if events else -1
            self.events.text = _events_table(events)


def _events_table(events: list[dict]) -> str:
    rows = []
    for e in reversed(events):
        change = ""
        if e.get("old") not in ("", None) or e.get("new") not in ("", None):
            change = (
                f"{html.escape(format_value(e.get('old')))} &rarr; {html.escape(format_value(e.get('new')))}"
            )
        rows.append(
            f"<tr class='event' data-kind='{html.escape(e['kind'])}'><td>{e['step']}</td>"
            f"<td>{e['time']:.3f}</td><td>{html.escape(e['kind'])}</td><td>{html.escape(str(e.get('name', '')))}</td>"
            f"<td>{change}</td><td>{html.escape(str(e.get('detail', '')))}</td></tr>"
        )
    head = "<tr><th>step</th><th>t [s]</th><th>kind</th><th>name</th><th>change</th><th>detail</th></tr>"
    return (
        "<div style='max-height:40vh;overflow:auto'><table style='font-family:monospace;font-size:0.9em'>"
        f"{head}{''.join(rows)}</table></div>"
    )


def make_document(link: RuntimeLink, picture_url: str | None, picture_note: str):
    """The Bokeh application function: one ConsolePage per browser session."""

    def start(doc) -> None:
        session = doc.session_context.id if doc.session_context else "?"
        who = f"browser session {session[:8]}"
        ConsolePage(doc, link, picture_url, picture_note, who).start()

    return start
