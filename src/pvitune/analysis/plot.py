"""The paper's Fig. 5 for one or more trials: ankle angle, normalised torque, normalised power and volitional input
against gait %, each the mean +- 2 SD over strides, with the able-bodied reference dashed.

PNG through matplotlib's Agg backend; HTML as a self-contained page embedding matplotlib's SVG.
"""

from __future__ import annotations

import html
import io
from pathlib import Path

import numpy as np

from ..reference import CITATION, load_reference
from .metrics import TrialAnalysis
from .strides import GRID_PCT

TRIAL_STYLE = {"passive": ("#8c8c8c", "Passive"), "pvic": ("#d62728", "PVIC"),
               "hvc_low": ("#6baed6", "PVI-HVC low intent"), "hvc_high": ("#08519c", "PVI-HVC high intent")}
_OTHER_COLOURS = ("#2ca02c", "#9467bd", "#ff7f0e", "#17becf")
PANELS = (("ankle_deg", "Ankle angle (deg)\ndorsiflexion +", "ankle_deg"),
          ("torque_nm_per_kg", "Torque (Nm/kg)\ndorsiflexing +, plantarflexor -", "torque_nm_per_kg"),
          ("power_w_per_kg", "Power (W/kg)\ngeneration +", "power_w_per_kg"),
          ("u", "Volitional input u\nplantarflexion +", None))
PLOT_SUFFIXES = (".png", ".html", ".htm")


def _figure(trials: list[TrialAnalysis], title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(15.5, 4.4), constrained_layout=True)
    bands = sorted({a.band for a in trials})
    for band in bands:
        ref = load_reference(band)
        refs = {"ankle_deg": ref.ankle_deg, "torque_nm_per_kg": ref.torque_nm_per_kg,
                "power_w_per_kg": ref.power_w_per_kg}
        for ax, (_, _, key) in zip(axes, PANELS):
            if key:
                label = "Able-bodied reference" + (f" ({band})" if len(bands) > 1 else "")
                ax.plot(ref.pct, refs[key], "--", color="#404040", lw=1.6, label=label, zorder=5)
    for i, a in enumerate(trials):
        colour, label = TRIAL_STYLE.get(a.metrics.name, (_OTHER_COLOURS[i % len(_OTHER_COLOURS)], a.metrics.name))
        label = f"{label} ({a.metrics.strides} strides)"
        for ax, (key, _, _) in zip(axes, PANELS):
            curves = a.curves.get(key)
            if curves is None or not np.isfinite(curves).any():
                continue
            mean = np.nanmean(curves, axis=0)
            sd = np.nanstd(curves, axis=0)
            if key == "u" and a.mode != "hvc":
                # decoded but not acting on the ankle outside hvc: a thin line, no band
                ax.plot(GRID_PCT, mean, color=colour, lw=1.0, ls=":")
                continue
            ax.fill_between(GRID_PCT, mean - 2 * sd, mean + 2 * sd, color=colour, alpha=0.18, lw=0)
            ax.plot(GRID_PCT, mean, color=colour, lw=2.0, label=label)
    for ax, (_, ylabel, _) in zip(axes, PANELS):
        ax.set_xlim(0, 100)
        ax.set_xlabel("Gait cycle (%)")
        ax.set_ylabel(ylabel)
        ax.axhline(0.0, color="#b0b0b0", lw=0.8, zorder=0)
        ax.grid(alpha=0.3)
    axes[3].set_ylim(-1.05, 1.05)
    axes[3].set_title("dotted: decoded, not applied (mode is not hvc)", fontsize=8, color="#555555")
    handles, labels = axes[0].get_legend_handles_labels()
    legend = fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 5), frameon=False,
                        title=f"Mean \u00b1 2 SD over strides. Reference: {CITATION}.", title_fontsize=8)
    legend.get_title().set_color("#555555")
    fig.suptitle(title, fontsize=12)
    return fig


def save_fig5(trials: list[TrialAnalysis], out: str | Path, title: str = "Ankle mechanics over the gait cycle"
              ) -> Path:
    """Write the figure as PNG or as an HTML page with the SVG embedded (chosen by the file suffix)."""
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in PLOT_SUFFIXES:
        raise ValueError(f"plot file must end in .png or .html, not {out.name!r}")
    import matplotlib.pyplot as plt

    order = list(TRIAL_STYLE)
    trials = sorted(trials, key=lambda a: order.index(a.metrics.name) if a.metrics.name in order else len(order))
    fig = _figure(trials, title)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        if suffix == ".png":
            fig.savefig(out, dpi=130)
        else:
            buf = io.StringIO()
            fig.savefig(buf, format="svg")
            svg = buf.getvalue()
            svg = svg[svg.index("<svg"):]
            out.write_text(
                "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
                f"<title>{html.escape(title)}</title></head>\n<body style=\"margin:1em;font-family:sans-serif\">\n"
                f"{svg}\n<p style=\"font-size:small;color:#555\">Reference: {html.escape(CITATION)}.</p>\n"
                "</body></html>\n", encoding="utf-8")
    finally:
        plt.close(fig)
    return out
