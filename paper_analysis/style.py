"""The look of every figure of the paper's analysis, in one place: the plot style and the colour of
each controller (the same controller has the same colour in Figures 3-6, the ensemble figure, the
sweep figures and the n-joint studies' figures)."""

STYLE = {"figure.dpi": 110, "axes.grid": True, "grid.alpha": 0.3, "axes.spines.top": False,
         "axes.spines.right": False, "legend.frameon": False, "font.size": 9}

#: the paper's controllers (Table 2) -> colour
CONTROLLERS = {"NDO-NTSMC": "#1f77b4", "NTSMC": "#d62728", "NDO-PD": "#2ca02c"}
#: colours for any other variant, in order of first appearance (none of the controllers' colours)
OTHERS = ["#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f"]


def colors(variants):
    """{variant: colour} for the variants of one figure: a controller of the paper keeps its colour,
    every other variant takes the next free one (cycling when there are more than OTHERS)."""
    out, spare = {}, 0
    for variant in variants:
        if variant in CONTROLLERS:
            out[variant] = CONTROLLERS[variant]
        elif variant not in out:
            out[variant] = OTHERS[spare % len(OTHERS)]
            spare += 1
    return out
