"""Figs. 12 and 14 drawn as the paper draws them, panel for panel (issue 23).

Forgber et al. (2017), Fig. 12: q_cond/q_s against Bi, one curve per phi, panels a-f for
(Pe, gamma_dot) = (0.01, 1e-2), (0.01, 1e-4), (100, 1e-2), (100, 1e-4), (1, 1e-2), (1, 1e-4);
Fig. 14: q_cond/q_s against Pe, one curve per Bi, panels a-d for (phi, gamma_dot) = (0.60,
1e-4), (0.64, 1e-4), (0.60, 1e-2), (0.64, 1e-2). Here, on the same axes and log scales:

* our extra gamma_dot = 1e-3 as a third column of starred panels, titled as ours;
* errors as bars; points the figures leave out (ordered, or drifting over their window) drawn
  hollow and unconnected; the legend outside the data;
* the values the paper states for a panel drawn on it (Fig. 12's onsets, Bi ~ 1e-2 at
  Pe = 0.01 and ~ 1 at Pe = 100; Fig. 14 a's three decades at Bi = 25);
* a panel without data says so in words.

The stage (:mod:`stages.paper_bed`) passes its rows (one per point) and saves the figures.
"""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from pyutils.io import save_figure_atomic

#: a colour per curve value, the same in every panel
_COLOURS = plt.get_cmap("viridis")

FIG12_PANELS = (("a", 0.01, 0.01), ("b", 0.01, 1e-4), ("b*", 0.01, 1e-3),
                ("c", 100.0, 0.01), ("d", 100.0, 1e-4), ("d*", 100.0, 1e-3),
                ("e", 1.0, 0.01), ("f", 1.0, 1e-4), ("f*", 1.0, 1e-3))
FIG14_PANELS = (("a", 0.60, 1e-4), ("b", 0.64, 1e-4), ("c", 0.60, 0.01), ("d", 0.64, 0.01),
                ("a*", 0.60, 1e-3), ("b*", 0.64, 1e-3))


def _colour(value: float, values: list[float]):
    order = sorted(set(values))
    return _COLOURS(0.85 * order.index(value) / max(len(order) - 1, 1))


def _empty(ax, text: str = "no points run for this panel") -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=8,
            color="0.4", wrap=True)
    ax.set_xticks([])
    ax.set_yticks([])


def _curve(ax, x_of, kept, flagged, colour, label) -> bool:
    """One curve: the kept points joined, with error bars; the flagged ones hollow, alone."""
    drawn = False
    if kept:
        kept = sorted(kept, key=x_of)
        ax.errorbar([x_of(r) for r in kept], [r["conductive"] for r in kept],
                    yerr=[r["conductive_error"] for r in kept], fmt="o-", ms=4, lw=1.2,
                    capsize=2, color=colour, label=label)
        drawn = True
    positive = [r for r in flagged if r["conductive"] > 0]
    if positive:
        ax.errorbar([x_of(r) for r in positive], [r["conductive"] for r in positive],
                    yerr=[r["conductive_error"] for r in positive], fmt="o", ms=5,
                    mfc="none", capsize=2, color=colour, label=None if drawn else label)
        drawn = True
    return drawn


def _split(rows, usable):
    kept = [r for r in rows if usable(r)]
    flagged = [r for r in rows if not usable(r) and r.get("law", "sqrt_area") == "sqrt_area"]
    return kept, flagged


def figure12(rows, usable, onsets: dict, path) -> None:
    """Fig. 12 as the paper's (plus the starred 1e-3 column): ``rows`` every point (a row of
    stages.paper_bed), ``usable`` the rule of the points the figures use, ``onsets`` the
    paper's onset Bi by Pe."""
    fig, axes = plt.subplots(3, 3, figsize=(12.5, 9.5), sharex=True)
    phis = sorted({r["phi"] for r in rows})
    for ax, (panel, peclet, gamma) in zip(axes.flat, FIG12_PANELS):
        mine = [r for r in rows if r["peclet"] == peclet and r["gamma_dot"] == gamma
                and r["biot"] > 0]
        ours = "*" in panel
        ax.set_title(f"{panel}  Pe = {peclet:g}, " + r"$\dot\gamma$" + f" = {gamma:g}"
                     + ("  (ours)" if ours else ""), fontsize=9,
                     color="0.35" if ours else "black")
        drawn = False
        for phi in phis:
            kept, flagged = _split([r for r in mine if r["phi"] == phi], usable)
            drawn |= _curve(ax, lambda r: r["biot"], kept, flagged,
                            _colour(phi, phis), f"phi = {phi:g}")
        if not drawn:
            _empty(ax)
            continue
        ax.set(xscale="log", yscale="log")
        onset = onsets.get(peclet)
        if onset is not None:
            ax.axvline(onset, color="crimson", ls="--", lw=1)
            ax.text(onset, 0.02, f" paper: onset\n Bi ~ {onset:g}", color="crimson",
                    fontsize=7, transform=ax.get_xaxis_transform(), va="bottom")
    for ax in axes[-1]:
        ax.set_xlabel("Bi")
    for ax in axes[:, 0]:
        ax.set_ylabel("q_cond / q_s")
    _legend_outside(fig, axes, "phi (hollow: ordered or drifting, left out)")
    fig.suptitle("Fig. 12: conductive flux against Bi, one curve per phi (region B, "
                 "Lees-Edwards)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.82, 0.97))
    _save(fig, path)


def figure14(rows, usable, path) -> None:
    """Fig. 14 as the paper's (plus the starred 1e-3 panels): q_cond against Pe, a curve per
    Bi; the paper's three decades at Bi = 25 drawn on panel a."""
    fig, axes = plt.subplots(3, 2, figsize=(9.5, 9.5), sharex=True)
    biots = sorted({r["biot"] for r in rows if r["biot"] > 0})
    for ax, (panel, phi, gamma) in zip(axes.flat, FIG14_PANELS):
        mine = [r for r in rows if r["phi"] == phi and r["gamma_dot"] == gamma
                and r["biot"] > 0]
        ours = "*" in panel
        ax.set_title(f"{panel}  " + r"$\phi$" + f" = {phi:g}, " + r"$\dot\gamma$"
                     + f" = {gamma:g}" + ("  (ours)" if ours else ""), fontsize=9,
                     color="0.35" if ours else "black")
        drawn = False
        for biot in biots:
            chosen = [r for r in mine if r["biot"] == biot]
            if len({r["peclet"] for r in chosen}) < 2:
                continue  # a curve against Pe needs two Pe at least
            kept, flagged = _split(chosen, usable)
            drawn |= _curve(ax, lambda r: r["peclet"], kept, flagged,
                            _colour(biot, biots), f"Bi = {biot:g}")
        if not drawn:
            _empty(ax, "no Bi with two or more Pe run for this panel")
            continue
        ax.set(xscale="log", yscale="log")
        if panel == "a":
            ax.text(0.97, 0.03, "paper: at Bi = 25, up to three orders of\nmagnitude "
                    "between Pe = 0.01 and 100;\nlittle influence of Pe at Bi <= 0.1",
                    transform=ax.transAxes, va="bottom", ha="right", fontsize=7,
                    color="crimson")
    for ax in axes[-1]:
        ax.set_xlabel("Pe")
    for ax in axes[:, 0]:
        ax.set_ylabel("q_cond / q_s")
    _legend_outside(fig, axes, "Bi (hollow: ordered or drifting, left out)")
    fig.suptitle("Fig. 14: conductive flux against Pe, one curve per Bi", fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.78, 0.97))
    _save(fig, path)


def _legend_outside(fig, axes, title: str) -> None:
    """One legend for the figure, right of the panels, each label once."""
    seen = {}
    for ax in np.ravel(axes):
        for handle, label in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(label, handle)
    if seen:
        order = sorted(seen, key=lambda label: float(label.split("= ")[1]))
        fig.legend([seen[label] for label in order], order, loc="center right",
                   fontsize=8, title=title, title_fontsize=7, frameon=False)


def _save(fig, path) -> None:
    save_figure_atomic(fig, path, dpi=110)
    plt.close(fig)
