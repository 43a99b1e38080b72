"""The Session tab: record named trials on the prosthesis, see each one's results as soon as it stops, compare two,
download the visit report.

The name is prefilled from the mode, the config version and (virtual patient) the walking speed, and follows them
until the clinician types their own. Each stopped trial is copied from the device and analysed in the background
(`SessionTrials`); its card shows the copy's progress, then the paper's metrics. A viewer sees all of it but cannot
start or stop a recording nor take the report (patient data): one line says why.
"""

from __future__ import annotations

import datetime as _dt
import logging
import math
import threading
from collections.abc import Mapping
from typing import Any

import numpy as np
import viser
import viser.uplot as uplot
from typing_extensions import override

from ...analysis.strides import GRID_PCT
from ...result import Result
from ..device_session import Frame
from ..handles import set_value
from ..layout import PanelContext
from ..panel import Panel
from ..plots import LinePlot, nice_range, series
from ..style import DANGER, MUTED, OK, REFERENCE, WARNING, box, esc, fmt, swatch
from ..trial_compare import Comparison, compare
from ..trials import STATE_WORDS, SessionTrials, Trial, duration_s, trial_name

log = logging.getLogger(__name__)

FIRST, SECOND = "#1864ab", "#c2255c"
FIRST_BAND, SECOND_BAND = "rgba(24,100,171,0.15)", "rgba(194,37,92,0.15)"
NONE = "(no trial with results yet)"
VIEWER_LINE = ("Viewer: you can watch the trials and their results; starting or stopping a recording and the "
               "report (patient data) need a clinician's identity.")
PLOTS = (("ankle_deg", "angle °, + dorsi", (-25.0, 20.0), 5.0, 220),
         ("torque_nm_per_kg", "Nm/kg, + dorsi", (-1.8, 0.6), 0.2, 200),
         ("power_w_per_kg", "W/kg, + generated", (-1.5, 3.0), 0.5, 190))
"""Ensemble key, y axis, initial y range (grown to fit), rounding step, height."""


def _metric_lines(trial: Trial) -> str:
    """The paper's metrics of a trial, in a clinician's words."""
    assert trial.analysis is not None
    m = trial.analysis.metrics
    rows = [("Strides analysed", f"{m.strides}"),
            ("Gait phase error", f"{fmt(m.gait_error_mean_pct, 1, ' %')} on average, "
                                 f"{fmt(m.gait_error_max_pct, 1, ' %')} at worst"),
            ("Ankle angle vs able-bodied", f"{fmt(m.angle_rmse_deg, 1, '°')} RMS"),
            ("Ankle torque vs able-bodied", f"{fmt(m.torque_rmse_nm_per_kg, 2, ' Nm/kg')} RMS"),
            ("Peak plantarflexion", fmt(m.peak_plantarflexion_deg, 1, "°")),
            ("Peak push-off torque", fmt(m.peak_torque_nm_per_kg, 2, " Nm/kg")),
            ("Peak power", fmt(m.peak_power_w_per_kg, 2, " W/kg")),
            ("Reference", trial.analysis.reference.label)]
    cells = "".join(f"<span style='color:{MUTED}'>{esc(k)}</span><span data-metric='{esc(k)}'>{esc(v)}</span>"
                    for k, v in rows)
    return f"<div style='display:grid;grid-template-columns:max-content auto;gap:0 10px'>{cells}</div>"


def trial_card(trial: Trial, recorded_s: float | None = None) -> str:
    """One trial: its name and state, then its progress, its results or why it has none."""
    when = _dt.datetime.fromtimestamp(trial.started).strftime("%H:%M")
    state = STATE_WORDS[trial.state]
    colour = {"ready": OK, "failed": DANGER, "recording": DANGER}.get(trial.state, WARNING)
    head = (f"<b>{esc(trial.label)}</b> <span style='color:{MUTED}'>· {when}</span> · "
            f"<span style='color:{colour};font-weight:600'>{esc(state)}</span>")
    body = ""
    if trial.state == "recording" and recorded_s is not None:
        body = f"<div>{recorded_s:.0f} s recorded on the prosthesis</div>"
    elif trial.state == "fetching":
        pct = 100.0 * trial.progress
        body = (f"<div style='background:#dee2e6;border-radius:3px;height:8px;margin:4px 0'><div "
                f"style='background:{FIRST};width:{pct:.0f}%;height:8px;border-radius:3px'></div></div>"
                f"<div style='color:{MUTED}'>{pct:.0f} % of {trial.samples or '?'} samples copied</div>")
    elif trial.state == "ready":
        seconds = duration_s(trial)
        body = (f"<div style='color:{MUTED}'>{fmt(seconds, 0, ' s')} of walking analysed</div>"
                + _metric_lines(trial))
    elif trial.state == "failed":
        body = f"<div style='color:{DANGER}'>{esc(trial.error)}</div>"
    strides = trial.analysis.metrics.strides if trial.analysis else ""
    return (f"<div data-testid='trial' data-number='{trial.number}' data-state='{trial.state}' "
            f"data-strides='{strides}' style='border:1px solid #dee2e6;border-radius:6px;padding:5px 8px;"
            f"margin:3px 0;line-height:1.45'><div>{head}</div>{body}</div>")


def comparison_html(c: Comparison) -> str:
    """The metric changes and what was changed on the prosthesis between the two trials."""
    rows = "".join(f"<tr><td>{esc(m.label)}</td><td style='text-align:right'>{esc(m.first)}</td>"
                   f"<td style='text-align:right'>{esc(m.second)}</td>"
                   f"<td style='text-align:right;font-weight:600'>{esc(m.change)}</td></tr>" for m in c.metrics)
    head = (f"<tr><th></th><th style='color:{FIRST}'>{c.first.number}</th><th style='color:{SECOND}'>"
            f"{c.second.number}</th><th>change</th></tr>")
    table = f"<table data-testid='compare-metrics' style='border-collapse:collapse;width:100%'>{head}{rows}</table>"
    if c.changes:
        changes = ("<div style='margin-top:4px'><b>Changed on the prosthesis between them</b></div><ul "
                   "data-testid='compare-changes' style='margin:2px 0;padding-left:18px'>"
                   + "".join(f"<li>{esc(line)}</li>" for line in c.changes) + "</ul>")
    else:
        changes = ("<div data-testid='compare-changes' style='margin-top:4px'>Nothing was changed on the prosthesis "
                   "between them.</div>")
    legend = (swatch(FIRST, f"trial {c.first.number}", band=FIRST_BAND)
              + swatch(SECOND, f"trial {c.second.number}", band=SECOND_BAND)
              + swatch(REFERENCE, f"able-bodied ({c.choice.label})", dashed=True))
    return (f"<div data-testid='session-compare'><div><b>{esc(c.first.label)}</b> "
            f"<span style='color:{MUTED}'>against</span> <b>{esc(c.second.label)}</b></div>{table}{changes}"
            f"<div style='margin-top:4px'>{legend}</div><div style='color:{MUTED}'>Mean ± 1 SD over the strides "
            "of each trial.</div></div>")


class SessionPanel(Panel):
    def __init__(self, ctx: PanelContext) -> None:
        if ctx.trials is None:
            raise ValueError("the Session tab needs DashboardApp(..., trials=SessionTrials(...))")
        self.trials: SessionTrials = ctx.trials
        self._reference = ctx.shown_reference
        self._can = ctx.access.can_tune
        gui = ctx.server.gui
        with ctx.layout.add_tab("Session", viser.Icon.CLIPBOARD_LIST):
            gui.add_html(f"<div style='color:{MUTED}'>Each trial is recorded on the prosthesis itself (nothing is "
                         "lost if the Wi-Fi drops), then copied here and analysed.</div>")
            self._viewer = gui.add_html(box(esc(VIEWER_LINE), testid="session-viewer") if not self._can else "")
            self._name = gui.add_text("Trial name", "", disabled=not self._can,
                                      hint="Prefilled from the mode, the config version and the speed")
            self._start = gui.add_button("Start trial", color="green", icon=viser.Icon.PLAYER_RECORD,
                                         disabled=not self._can)
            self._stop = gui.add_button("Stop trial", color="red", icon=viser.Icon.PLAYER_STOP, visible=False,
                                        disabled=not self._can)
            self._message = gui.add_html("")
            self._list = gui.add_html("")
            self._retry = gui.add_button("Copy and analyse again", icon=viser.Icon.REFRESH, visible=False,
                                         disabled=not self._can)
            with gui.add_folder("Compare two trials"):
                self._first = gui.add_dropdown("First trial", (NONE,))
                self._second = gui.add_dropdown("Second trial", (NONE,))
                self._comparison = gui.add_html("")
                self._plots = {key: LinePlot(gui, "gait %", axis, [
                    series("able-bodied", REFERENCE, 1.4, dash=(6, 4)),
                    series("1", FIRST, 2.0), series("1 +SD", FIRST_BAND, 0.5), series("1 −SD", FIRST_BAND, 0.5),
                    series("2", SECOND, 2.0), series("2 +SD", SECOND_BAND, 0.5), series("2 −SD", SECOND_BAND, 0.5)],
                    (0, 100), y_range, height=height, legend=False, bands=(
                        uplot.Band(series=(3, 4), fill=FIRST_BAND), uplot.Band(series=(6, 7), fill=SECOND_BAND)))
                    for key, axis, y_range, _, height in PLOTS}
            self._report = gui.add_button("Download the visit report", icon=viser.Icon.DOWNLOAD, disabled=True)
            self._report_note = gui.add_html("")
        self._name.on_update(self._on_name)
        self._start.on_click(self._on_start)
        self._stop.on_click(self._on_stop)
        self._retry.on_click(lambda _e: self._retry_failed())
        self._first.on_update(self._on_choice)
        self._second.on_update(self._on_choice)
        self._report.on_click(self._on_report)
        self._typed = False
        """The clinician typed a name: stop prefilling until the next trial starts."""
        self._prefilled: str | None = None
        """The name this tab last wrote into the field (another value there was typed, even before `_on_name`,
        which runs on viser's thread pool, has said so)."""
        self._chosen = False
        """The clinician picked the trials to compare: keep them when new ones arrive."""
        self._notice: Result | None = None
        """A refusal of this tab's own (an empty name), shown until the next click."""
        self._report_state: tuple[str, str] = ("", "")
        """(colour, sentence) about the last report (written by the report thread, drawn by refresh)."""
        self._report_thread: threading.Thread | None = None
        self._drawn: tuple[Any, ...] | None = None
        self._compared: tuple[Any, ...] | None = None

    # ---- callbacks ----
    def _on_name(self, event: viser.GuiEvent) -> None:
        if event.client is not None:
            self._typed = True

    def _on_choice(self, event: viser.GuiEvent) -> None:
        if event.client is not None:
            self._chosen = True

    def _on_start(self, _event: viser.GuiEvent) -> None:
        self.start()

    def _on_stop(self, _event: viser.GuiEvent) -> None:
        self.stop()

    def start(self) -> Result:
        if not self._can:
            return Result.refused(VIEWER_LINE)
        shown = self._reference(None)
        result = self.trials.start(self._name.value, shown.choice if shown.from_profile else None)
        self._notice = None if result.ok else result
        if result.ok:
            self._typed, self._prefilled = False, None
        return result

    def stop(self) -> Result:
        if not self._can:
            return Result.refused(VIEWER_LINE)
        result = self.trials.stop()
        self._notice = None if result.ok else result
        return result

    def _retry_failed(self) -> None:
        if self._can:
            for trial in self.trials.snapshot():
                if trial.state == "failed":
                    self.trials.retry(trial.number)

    def _on_report(self, event: viser.GuiEvent) -> None:
        client = event.client
        if client is None or not self._can or (self._report_thread and self._report_thread.is_alive()):
            return
        self._report_state = (MUTED, "Writing the report…")
        self._report_thread = threading.Thread(target=self._send_report, args=(client,), name="dashboard-report",
                                               daemon=True)
        self._report_thread.start()

    def _send_report(self, client: viser.ClientHandle) -> None:
        """Render (matplotlib: seconds) off the callback pool, then hand the file to the browser that asked."""
        try:
            text = self.trials.report_html()
        except ValueError as exc:
            self._report_state = (DANGER, str(exc))
            return
        except Exception as exc:  # a figure that cannot be drawn: say so instead of "Writing…" for ever
            log.exception("visit report")
            self._report_state = (DANGER, f"The report could not be written: {exc}")
            return
        name = f"visit-report-{_dt.datetime.now().strftime('%Y%m%d-%H%M')}.html"
        client.send_file_download(name, text.encode("utf-8"), save_immediately=True)
        self._report_state = (OK, f"Report {name} sent to your browser's downloads.")

    # ---- drawing (refresh thread) ----
    @override
    def refresh(self, frame: Frame) -> None:
        trials = self.trials.snapshot()
        active = next((t for t in trials if t.state in ("starting", "recording", "stopping")), None)
        self._prefill(frame, trials, active is not None)
        status: Mapping[str, Any] = frame.status or {}
        recorder: Mapping[str, Any] = status.get("recording") or {}
        samples = recorder.get("samples") if active and recorder.get("active") == active.recording else None
        recorded_s = samples / float(status.get("rate_hz") or 220.0) if isinstance(samples, int) else None
        busy = self.trials.busy
        self._start.visible = active is None
        self._stop.visible = active is not None
        self._start.disabled = not self._can or busy or not frame.connected
        self._stop.disabled = not self._can or busy or active is None or active.state != "recording"
        message = self._notice or self.trials.message
        key = (self.trials.revision, recorded_s, message, self._report_state)
        if key != self._drawn:
            self._drawn = key
            self._message.content = (box(esc(message.message), "#fff5f5", DANGER, "session-message")
                                     if message and not message.ok else "")
            cards = "".join(trial_card(t, recorded_s if t is active else None) for t in reversed(trials))
            self._list.content = ("<div data-testid='session-trials'>"
                                  + (cards or f"<div style='color:{MUTED}'>No trial yet in this session.</div>")
                                  + "</div>")
            self._retry.visible = any(t.state == "failed" and t.recording for t in trials)
            colour, text = self._report_state
            self._report_note.content = (f"<div data-testid='report-note' style='color:{colour}'>{esc(text)}</div>"
                                         if text else "")
        ready = [t for t in trials if t.state == "ready"]
        self._report.disabled = not (self._can and ready)
        self._draw_comparison(ready)

    def _prefill(self, frame: Frame, trials: list[Trial], recording: bool) -> None:
        if self._typed or recording or not frame.status:
            return
        if self._prefilled is not None and self._name.value != self._prefilled:
            self._typed = True  # keystrokes arrived before their callback: never write over them
            return
        name = trial_name(frame.status, frame.config_version)
        taken = {t.name for t in trials}
        unique, n = name, 2
        while unique in taken:
            unique, n = f"{name} ({n})", n + 1
        if self._name.value != unique:
            set_value(self._name, unique)
        self._prefilled = unique

    def _draw_comparison(self, ready: list[Trial]) -> None:
        labels = tuple(t.label for t in ready) or (NONE,)
        if tuple(self._first.options) != labels:
            self._first.options = labels
            self._second.options = labels
            if not self._chosen and len(ready) >= 2:  # the last two, unless the clinician chose
                set_value(self._first, labels[-2])
                set_value(self._second, labels[-1])
        by_label = {t.label: t for t in ready}
        first, second = by_label.get(self._first.value), by_label.get(self._second.value)
        key = (first.label if first else None, second.label if second else None)
        if key == self._compared:
            return
        self._compared = key
        if first is None or second is None or first is second:
            self._comparison.content = (f"<div data-testid='session-compare' style='color:{MUTED}'>Choose two "
                                        "different trials with results to compare them.</div>")
            for plot in self._plots.values():
                plot.set_data(GRID_PCT, *(GRID_PCT * math.nan for _ in range(plot.n_lines)))
            return
        c = compare(first, second)
        self._comparison.content = comparison_html(c)
        for key_, _, y_range, step, _ in PLOTS:
            a, b = c.ensembles[key_]
            ref = c.reference[key_]
            lines = (ref, a.mean, a.mean + a.sd, a.mean - a.sd, b.mean, b.mean + b.sd, b.mean - b.sd)
            values = np.concatenate(lines)
            values = values[np.isfinite(values)]
            lo, hi = y_range
            if values.size:
                lo, hi = min(lo, float(values.min())), max(hi, float(values.max()))
            plot = self._plots[key_]
            plot.set_ranges(y_range=nice_range(lo, hi, step))
            plot.set_data(GRID_PCT, *lines)

    @override
    def close(self) -> None:
        if self._report_thread is not None:
            self._report_thread.join(timeout=10.0)
