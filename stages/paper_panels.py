"""The paper's figures drawn as the paper draws them, panel for panel (issue 23): Figs. 12 and
14 (below), and Figs. 5-6, 9, 10, 11, 13 and 15 (:func:`figure56` ... :func:`figure15`, alike
through one panel helper: a curve per the paper's curve variable, errors as bars, flagged
points hollow, the paper's stated values drawn on their panel, the legend outside, an empty
panel said in words).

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


# ------------------------------------------------- Figs. 5-6, 9, 10-11, 13, 15 (issue 23)
def _panels(panels, *, x_of, curve_of, curve_name, usable, path, suptitle, xlabel,
            ylabel="q_cond / q_s", y_of=None, error_of=None, guides=None, ncols=2,
            xscale="log", yscale="log", legend_title=None, empty="no points run for this "
            "panel", connect=True) -> dict:
    """Panels drawn alike: ``panels`` (label, title, rows[, overrides of x_of, y_of, error_of,
    xlabel, ylabel]) one axes each; a curve per
    ``curve_of(row)`` (the same colour in every panel, labelled ``curve_name = value``), kept
    points joined with error bars, flagged ones (not ``usable``) hollow and alone; ``guides``
    (label -> callable(ax)) draws the paper's values on a panel; an empty panel says so.
    Returns each panel's curves drawn (label -> count; 0: the panel says it is empty)."""
    y_of = y_of or (lambda r: r["conductive"])
    error_of = error_of or (lambda r: r.get("conductive_error", 0.0))
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.6 * ncols + 2.2, 3.6 * nrows),
                             squeeze=False, layout="constrained")
    values = sorted({curve_of(r) for _, _, rows, *_ in panels for r in rows})
    curves = {}
    defaults = {"x_of": x_of, "y_of": y_of, "error_of": error_of, "xlabel": xlabel,
                "ylabel": ylabel}
    for ax, (label, title, rows, *override) in zip(axes.flat, panels):
        ax.set_title(f"{label}  {title}", fontsize=9)
        chosen_axes = {**defaults, **(override[0] if override else {})}
        x_of, y_of, error_of = (chosen_axes[k] for k in ("x_of", "y_of", "error_of"))
        drawn = False
        curves[label] = 0
        for value in values:
            chosen = sorted((r for r in rows if curve_of(r) == value), key=x_of)
            kept = [r for r in chosen if usable(r)]
            flagged = [r for r in chosen if not usable(r) and y_of(r) > 0]
            colour = _colour(value, values)
            name = f"{curve_name} = {value:g}"
            if kept:
                ax.errorbar([x_of(r) for r in kept], [y_of(r) for r in kept],
                            yerr=[error_of(r) for r in kept], fmt="o-" if connect else "o",
                            ms=4, lw=1.2, capsize=2, color=colour, label=name)
            if flagged:
                ax.errorbar([x_of(r) for r in flagged], [y_of(r) for r in flagged],
                            yerr=[error_of(r) for r in flagged], fmt="o", ms=5, mfc="none",
                            capsize=2, color=colour, label=None if kept else name)
            drawn |= bool(kept or flagged)
            curves[label] += bool(kept or flagged)
        if not drawn:
            _empty(ax, empty)
            continue
        ax.set(xscale=xscale, yscale=yscale, xlabel=chosen_axes["xlabel"],
               ylabel=chosen_axes["ylabel"])
        drawn_before = len(ax.lines)
        if guides and label in guides:
            guides[label](ax)
        # the axes span the points and the paper's guides (a bar longer than its value runs
        # off a log axis instead of squashing the panel)
        heights = [y_of(r) for r in rows if y_of(r) > 0] + [
            y for line in ax.lines[drawn_before:] for y in line.get_ydata() if y > 0]
        if heights and yscale == "log":
            ax.set_ylim(min(heights) / 3.0, max(heights) * 3.0)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    seen = {}
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(label, handle)
    if seen:  # each curve once, in the order of its value
        order = {f"{curve_name} = {value:g}": index for index, value in enumerate(values)}
        seen = dict(sorted(seen.items(), key=lambda item: order.get(item[0], len(order))))
        fig.legend(list(seen.values()), list(seen), loc="outside right center", fontsize=8,
                   frameon=False, title=legend_title or f"{curve_name}\n(hollow: ordered or "
                   f"drifting,\nleft out)", title_fontsize=7)
    fig.suptitle(suptitle, fontsize=10)
    _save(fig, path)
    return curves


def _guide_label(ax, text: str, where=(0.03, 0.97)) -> None:
    ax.text(*where, text, transform=ax.transAxes, va="top", ha="left", fontsize=7,
            color="crimson")


def figure9(rows, usable, slope: float, path) -> dict:
    """Fig. 9 as the paper's: q_cond/q_s against gamma_dot at Pe = 0.01, a curve per Bi; panel
    a phi = 0.58 with the paper's slope of two drawn, b phi = 0.64 (flat). ``rows`` one per
    (phi, gamma_dot, Bi) (the largest box run)."""
    def slope_guide(ax):
        xs = [x for line in ax.lines for x in line.get_xdata()]
        ys = [y for line in ax.lines for y in line.get_ydata()]
        x0, y0 = min(xs), min(ys)
        guide = np.array([x0, x0 * 100.0])
        ax.plot(guide, y0 * (guide / x0) ** slope, "--", color="crimson", lw=1)
        _guide_label(ax, f"paper: constant slope of {slope:g} (dashed)")

    def flat_guide(ax):
        _guide_label(ax, "paper: constant for every shear rate")
    panels = [(panel, f"phi = {phi:g}, Pe = 0.01",
               [r for r in rows if r["phi"] == phi and r["peclet"] == 0.01 and r["biot"] > 0])
              for panel, phi in (("a", 0.58), ("b", 0.64))]
    return _panels(panels, x_of=lambda r: r["gamma_dot"], curve_of=lambda r: r["biot"],
                   curve_name="Bi", usable=usable, path=path,
                   guides={"a": slope_guide, "b": flat_guide}, xlabel="gamma_dot",
                   suptitle="Fig. 9: conductive flux against the dimensionless shear rate, "
                            "one curve per Bi (largest box run per point)")


def figure13(rows, usable, path) -> dict:
    """Fig. 13 as the paper's: q_cond/q_s against Pi^-1 = Bi/Pe at gamma_dot = 1e-2, a curve
    per Pe; panels a phi = 0.58, b phi = 0.64."""
    def falls_guide(ax):
        _guide_label(ax, "paper: q_cond decreases as Pe increases (at one Pi)", (0.03, 0.08))
    panels = [(panel, f"phi = {phi:g}, gamma_dot = 0.01",
               [r for r in rows if r["phi"] == phi and r["gamma_dot"] == 0.01
                and r["biot"] > 0]) for panel, phi in (("a", 0.58), ("b", 0.64))]
    return _panels(panels, x_of=lambda r: r["biot"] / r["peclet"],
                   curve_of=lambda r: r["peclet"], curve_name="Pe", usable=usable, path=path,
                   guides={"a": falls_guide}, xlabel="Pi^-1 = Bi / Pe",
                   suptitle="Fig. 13: conductive flux against Pi^-1 = Bi / Pe, one curve per Pe")


def figure10_11(rows, usable, rognon_coefficient: float, path) -> None:
    """Figs. 10 and 11 as the paper's: q_conv/q_s against Pe at Bi = 1e-4; Fig. 10 a curve per
    gamma_dot (a phi = 0.54, b 0.62), Fig. 11 a curve per phi (a gamma_dot = 0.1, b 1e-2);
    Rognon's q_conv ~ 1e-2 gamma_dot Pe drawn where its gamma_dot is the panel's."""
    def rognon(gamma):
        def draw(ax):
            pe = np.array(ax.get_xlim())
            ax.plot(pe, rognon_coefficient * gamma * pe, ":", color="crimson", lw=1)
            _guide_label(ax, f"Rognon: {rognon_coefficient:g} gamma_dot Pe at gamma_dot = "
                             f"{gamma:g} (dotted)")
        return draw
    convective = {"y_of": lambda r: r["convective"], "error_of": lambda r: r["convective_error"],
                  "ylabel": "q_conv / q_s", "xlabel": "Pe"}
    low = [r for r in rows if r["biot"] == 1e-4]
    _panels([(panel, f"phi = {phi:g}, Bi = 1e-4", [r for r in low if r["phi"] == phi])
             for panel, phi in (("a", 0.54), ("b", 0.62))],
            x_of=lambda r: r["peclet"], curve_of=lambda r: r["gamma_dot"],
            curve_name="gamma_dot", usable=usable, path=path.with_name(
                path.stem.replace("10_11", "10") + path.suffix),
            suptitle="Fig. 10: convective flux against Pe, one curve per gamma_dot",
            **convective)
    _panels([(panel, f"gamma_dot = {gamma:g}, Bi = 1e-4",
              [r for r in low if r["gamma_dot"] == gamma])
             for panel, gamma in (("a", 0.1), ("b", 0.01))],
            x_of=lambda r: r["peclet"], curve_of=lambda r: r["phi"], curve_name="phi",
            usable=usable, path=path.with_name(path.stem.replace("10_11", "11") + path.suffix),
            guides={"a": rognon(0.1), "b": rognon(0.01)},
            suptitle="Fig. 11: convective flux against Pe, one curve per phi", **convective)


def figure15(rows, usable, critical: float, exponent_a: float, exponent_b: float, biot: float,
             panel: str, path) -> None:
    """Fig. 15 (panel a: Bi = 1e-4, b: Bi = 2): q_cond against gamma_dot as measured, beside
    it rescaled with the paper's exponents (the paper's values on the chart), a curve per phi
    (both sides of phi_c)."""
    def distance(r):
        return abs(r["phi"] - critical)
    mine = [r for r in rows if r["biot"] == biot and r["peclet"] == 0.01
            and r["phi"] != critical]
    rescaled = {"x_of": lambda r: r["gamma_dot"] / distance(r) ** exponent_b,
                "y_of": lambda r: r["conductive"] / distance(r) ** exponent_a,
                "error_of": lambda r: (r.get("conductive_error", 0.0)
                                       / distance(r) ** exponent_a),
                "xlabel": "gamma_dot / |phi - phi_c|^b",
                "ylabel": "(q_cond / q_s) / |phi - phi_c|^a"}
    _panels([(f"{panel}, as measured", f"Bi = {biot:g}, Pe = 0.01", mine),
             (f"{panel}, rescaled", f"paper: phi_c = {critical:g}, a = {exponent_a:.3g}, "
                                    f"b = {exponent_b:.3g}", mine, rescaled)],
            x_of=lambda r: r["gamma_dot"], curve_of=lambda r: r["phi"], curve_name="phi",
            usable=usable, path=path, xlabel="gamma_dot",
            suptitle=f"Fig. 15{panel}: conductive flux, measured and rescaled as the paper "
                     f"rescales it, one curve per phi")


def figure56(profiles, path) -> None:
    """Figs. 5 and 6 as the paper's: theta = T - T_f across region B against y*, ours at the
    paper's gamma_dot = 1e-3 (others dotted) beside Eq. 36 with the paper's g*. ``profiles``
    figure name -> list of (gamma_dot, y*, theta, paper curve (y, theta) or None, caption)."""
    names = list(profiles)
    fig, axes = plt.subplots(1, max(len(names), 1), figsize=(5.2 * max(len(names), 1) + 1.5,
                                                          3.9), squeeze=False)
    for ax, name in zip(axes.flat, names):
        series = profiles[name]
        ax.set_title(f"{name}: {series[0][4]}" if series else name, fontsize=9)
        if not series:
            _empty(ax)
            continue
        for gamma, y, theta, paper, _ in series:
            ax.plot(y, theta, "o-" if gamma == 1e-3 else "x:", ms=4,
                    color="black" if gamma == 1e-3 else None,
                    label=f"ours, gamma_dot = {gamma:g}")
            if paper is not None:
                ax.plot(*paper, "--", color="crimson", lw=1.2, label="paper: Eq. 36 with its g*")
        ax.set(xlabel="y* (region B)", ylabel="theta = T - T_f [K]")
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    if not names:
        _empty(axes[0, 0])
    fig.suptitle("Figs. 5, 6: mean temperature across region B (phi = 0.64)", fontsize=10)
    fig.tight_layout()
    _save(fig, path)
