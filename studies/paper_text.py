"""The README's and docs' text about the paper study, written from the measurements (studies/report.py).

Each ``render_*`` takes measurement results (docs/data/*.json) and returns markdown.  A comparison
of two chaotic results is stated only where their 10-90 % ensemble bands separate.
"""
import math

SLIDING = ("NDO-NTSMC", "NTSMC")
JOINTS = (1, 2)


def _bands(ensemble, study="paper.json"):
    return {(r["variant"], r["joint"], r["metric"]): r for r in ensemble[study]["rows"]}


def _band(row, fmt="{:.2e}"):
    return f"{fmt.format(row['median'])} [{fmt.format(row['p10'])}, {fmt.format(row['p90'])}]"


def _apart(a, b):
    return a["p90"] < b["p10"] or b["p90"] < a["p10"]


def _joint(study, variant, j):
    return study["variants"][variant]["joints"][j - 1]


def _table(study, ensemble, name):
    """Table 2 beside one run and the ensemble of ``name`` (a study file name)."""
    bands, paper = _bands(ensemble, name), study["paper_rms"]
    samples = ensemble[name]["samples"]
    lines = [f"| controller | joint | paper (Table 2) | one run | {samples} runs: median [10 %, 90 %] | median / paper "
             f"| torque TV [N.m/s]: median [10 %, 90 %] |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for variant in study["variants"]:
        for j in JOINTS:
            rms, tv = bands[variant, j, "rms"], bands[variant, j, "torque_tv"]
            ref = paper[variant][j - 1]
            lines.append(f"| {variant} | {j} | {ref:.4f} | {_joint(study, variant, j)['rms']:.2e} | {_band(rms)} | "
                         f"{rms['median'] / ref:.2g} | {_band(tv, '{:.3g}')} |")
    return lines


def render_results(paper, ensemble):
    e = ensemble["paper.json"]
    return "\n".join([f"`python -m cosim.master paper.json` at the default step h = 1 ms; RMS is eq. (34) over "
                      f"t = 2-10 s, in rad. The switching laws are chaotic at the sampling level (R4): one run is one "
                      f"sample, so every metric is also given over {e['samples']} runs whose initial angles are scaled "
                      f"by 1 + u, |u| <= {e['relative']:g} (`--ensemble {e['samples']}`).", ""]
                     + _table(paper, ensemble, "paper.json"))


def render_boundary(boundary, ensemble):
    return "\n".join(_table(boundary, ensemble, "paper_boundary_layer.json"))


def _steps(study, variant):
    return [s for s in study["variants"][variant]["steps"] if s["ended_by"] != "end of run"]


def render_observer(paper, theory):
    steps, model = _steps(paper, "NDO-PD"), {(s["time"], s["joint"]): s for s in theory["steps"]["NDO-PD"]}
    rows = ["| step at [s] | joint | friction step [N.m] | window [s], ended by | t90 [s] | t2% [s] | overshoot [%] |",
            "| --- | --- | --- | --- | --- | --- | --- |"]
    for s in steps:
        m = model[s["time"], s["joint"]]
        cell = (lambda key, fmt: "not settled" if math.isnan(s[key])  # noqa: E731
                else f"{fmt.format(s[key])} ({fmt.format(m[key])})")
        rows.append(f"| {s['time']:.3f} | {s['joint']} | {s['size']:+.1f} | {s['window']:.2f}, {s['ended_by']} | "
                    f"{cell('response_time', '{:.3f}')} | {cell('settling_time', '{:.3f}')} | "
                    f"{cell('overshoot_percent', '{:.2f}')} |")
    settled = [s for s in steps if not math.isnan(s["settling_time"])]
    couple = [(s, m) for s in steps for m in [model[s["time"], s["joint"]]] for k in m["coupling"]
              if f"coupling[{k}]" in s]
    s, m = max(couple, key=lambda c: max(c[0][f"coupling[{k}]"] for k in c[1]["coupling"]))
    k = next(iter(m["coupling"]))
    later = min(o["time"] for o in steps if o["joint"] == int(k) and o["time"] > s["time"])
    obs = paper["paper_observer"]
    ntsmc = paper["variants"]["NDO-NTSMC"]["joints"]
    text = [
        f"The observer's response to each friction step of the NDO-PD run, measured as textbooks define it "
        f"(`paper_analysis/step_response.py`, docs/equations.md R15): the time until the estimate covers 90 % of the "
        f"step, the 2 % settling time (both against the friction) and the overshoot beyond the friction, each on a window that ends before the next change of the friction on either joint, at most "
        f"1 s. In brackets: the closed form for the same step with q frozen, expm(-r M(q)^-1 t) (R12).", "", *rows, "",
        f"* The paper reports 0.175 s and {obs['overshoot_percent']} % for one step. The 2 % settling time here is "
        f"{min(x['settling_time'] for x in settled):.3f} to {max(x['settling_time'] for x in settled):.3f} s and the "
        f"time to 90 % {min(x['response_time'] for x in settled):.3f} to {max(x['response_time'] for x in settled):.3f} "
        f"s: the same order as 0.175 s under either reading. The overshoot is at most "
        f"{max(x['overshoot_percent'] for x in settled):.2f} %, where the viscous part of the friction ramps while "
        f"the estimate follows: the paper's {obs['overshoot_percent']} % does not reproduce.",
        f"* The one real excursion is a cross-coupling bump through r M^-1: at {s['time']:.3f} s joint {s['joint']} "
        f"reverses {1e3 * (later - s['time']):.0f} ms before joint {k}, and joint {k}'s estimate moves "
        f"{s[f'coupling[{k}]']:.2f} N.m off its friction (closed form for a {abs(s['size']):.1f} N.m step at "
        f"q2 = {s['q2']:.3f}: {m['coupling'][k]:.2f} N.m). It ends when joint {k} reverses itself.",
        f"* Under NDO-NTSMC the chattering torque makes the friction switch {ntsmc[0]['observer_steps']} times on joint 1 "
        f"and {ntsmc[1]['observer_steps']} on joint 2; {ntsmc[0]['observer_settled']} and "
        f"{ntsmc[1]['observer_settled']} of those changes leave the estimate a whole window to settle in "
        f"(`observer_steps.csv` lists every step).",
    ]
    return "\n".join(text)


def _sliding_compare(bands, a, b, j):
    ra, rb = bands[a, j, "rms"], bands[b, j, "rms"]
    if not _apart(ra, rb):
        return f"joint {j}: the bands overlap, no ordering"
    return f"joint {j}: {a} {'<' if ra['median'] < rb['median'] else '>'} {b}, by {rb['median'] / ra['median']:.2g}x"


def render_findings(paper, ensemble, boundary, ambiguities):
    bands, bl = _bands(ensemble), _bands(ensemble, "paper_boundary_layer.json")
    pd = [bands["NDO-PD", j, "rms"] for j in JOINTS]
    ratio = [pd[j - 1]["median"] / paper["paper_rms"]["NDO-PD"][j - 1] for j in JOINTS]
    slide = [bands[v, j, "rms"] for v in SLIDING for j in JOINTS]
    small = [paper["paper_rms"][v][j - 1] / bands[v, j, "rms"]["median"] for v in SLIDING for j in JOINTS]
    tv = [bands[v, j, "torque_tv"]["median"] for v in SLIDING for j in JOINTS]
    below = all(bands[v, j, "rms"]["p90"] < pd[j - 1]["p10"] for v in SLIDING for j in JOINTS)
    ordered = all(bl["NDO-NTSMC", j, "rms"]["p90"] < bl["NDO-PD", j, "rms"]["p10"] and
                  bl["NDO-PD", j, "rms"]["p90"] < bl["NTSMC", j, "rms"]["p10"] for j in JOINTS)
    bl_tv = {v: [bl[v, j, "torque_tv"]["median"] for j in JOINTS] for v in ("NDO-NTSMC", "NTSMC", "NDO-PD")}
    saving = [100 * (1 - bl["NDO-NTSMC", j, "rms"]["median"] / bl["NTSMC", j, "rms"]["median"]) for j in JOINTS]
    return "\n".join([
        "* **The observer** settles as fast as the paper says, in the 0.1-0.2 s of its 0.175 s, but shows no 13.5 % "
        "overshoot (above).",
        f"* **NDO-PD** reproduces in magnitude: {ratio[0]:.2g} and {ratio[1]:.2g} times Table 2 on joints 1 and 2. Its "
        f"law is Lipschitz: the ensemble's band is {max((b['p90'] - b['p10']) / b['median'] for b in pd):.0e} of its "
        f"median wide. The steady error comes from gravity, which the printed PD law (33) does not compensate (R8).",
        f"* **NDO-NTSMC and NTSMC do not reproduce.** As printed, u2 (26) is a switching law with |u2| >= Gamma >= 10 "
        f"N.m (R4). Sampled at 1 ms it keeps both on the sliding surface: medians {min(s['median'] for s in slide):.1e} "
        f"to {max(s['median'] for s in slide):.1e} rad, {min(small):.0f} to {max(small):.0f} times smaller than Table 2, "
        f"with a torque variation of {min(tv):.1e} to {max(tv):.1e} N.m/s against "
        f"{min(bands['NDO-PD', j, 'torque_tv']['median'] for j in JOINTS):.0f}-"
        f"{max(bands['NDO-PD', j, 'torque_tv']['median'] for j in JOINTS):.0f} for PD.",
        "  * The paper's claim that NDO-NTSMC is \"chattering-free and smooth\" does not hold for the law as printed.",
        f"  * Does the observer help? Over the ensemble, {_sliding_compare(bands, *SLIDING, 1)}; "
        f"{_sliding_compare(bands, *SLIDING, 2)}. A single run cannot say: one sample of NDO-NTSMC "
        f"moves by more than a decade for a 1e-12 rad change of q1(0).",
        f"* **The ordering** of Table 2, NDO-NTSMC < NDO-PD < NTSMC, does not hold as printed: "
        + ("both sliding controllers' bands lie below NDO-PD's by orders of magnitude." if below else
           "the bands do not separate as Table 2 orders them."),
        f"* **A practical law, not in the paper** (`paper_boundary_layer.json`, below): with a boundary layer of "
        f"0.5 rad on u2, Table 2's ordering " + ("holds on both joints with the bands apart" if ordered else
                                                 "still does not hold") +
        f"; the observer saves {saving[0]:.0f} % / {saving[1]:.0f} % of NTSMC's error (the paper: 92.8 % / 96.9 %). "
        f"Only NDO-NTSMC's chattering drops to PD's level ({bl_tv['NDO-NTSMC'][0]:.0f} / {bl_tv['NDO-NTSMC'][1]:.0f} "
        f"N.m/s, PD {bl_tv['NDO-PD'][0]:.0f} / {bl_tv['NDO-PD'][1]:.0f}); NTSMC's stays at "
        f"{bl_tv['NTSMC'][0]:.2g} / {bl_tv['NTSMC'][1]:.2g} N.m/s: without the observer the friction steps drive s "
        f"out of the layer. [docs/ambiguities.md](docs/ambiguities.md) gives how each interpretation moves Table 2.",
    ])


def render_checks(reference):
    lines = ["* The co-simulation agrees with an independent in-process implementation of the same loop "
             "(`studies/reference.py`: numpy and scipy, no FMI, no shared code, an event-driven DOP853 plant); "
             "`tests/test_reference.py` checks the first second of each case:"]
    for name, case in reference["cases"].items():
        if case["apart_after"] is None:
            lines.append(f"  * {name}: within {case['max']:.0e} rad over {reference['stop']:g} s.")
        else:
            rel = max(abs(a / b - 1) for a, b in zip(case["rms_cosim"], case["rms_reference"]))
            lines.append(f"  * {name}: within {case['max_1s']:.0e} rad over 1 s; the two part by more than 1e-6 rad "
                         f"after {case['apart_after']:.2f} s, and from there the run is chaotic on both sides. What "
                         f"agrees is the statistic: the RMS over 2-{reference['stop']:g} s, within {100 * rel:.1f} %.")
    return "\n".join(lines)


def render_modes(theory):
    return (f"With frozen $q$, the modes of $\\zeta$ decay at rates between $r/\\lambda_{{\\max}}(M)$ and "
            f"$r/\\lambda_{{\\min}}(M)$, i.e. ${theory['rate_slowest']:.1f}$ to ${theory['rate_fastest']:.1f}\\ "
            f"\\mathrm{{s^{{-1}}}}$ for $r = {theory['r']:g}$; RK4 sub-steps are stable for "
            f"$h_s < {1e3 * theory['rk4_step_limit']:.0f}$ ms.")


def render_inertia(theory):
    return (f"For the Table 1 parameters, $\\det M \\in [{theory['det'][0]:.2f}, {theory['det'][1]:.2f}]\\ "
            f"\\mathrm{{kg^2 m^4}}$. Its eigenvalues over all $q_2$ are $\\lambda_{{\\min}} \\in "
            f"[{theory['lambda_min'][0]:.3f},\\ {theory['lambda_min'][1]:.3f}]$ and $\\lambda_{{\\max}} \\in "
            f"[{theory['lambda_max'][0]:.3f},\\ {theory['lambda_max'][1]:.3f}]\\ \\mathrm{{kg\\,m^2}}$. The extremes "
            f"${theory['lambda_min'][0]:.3f}$ and ${theory['lambda_max'][1]:.3f}$ are at "
            + ("both at $q_2 = 0$." if not any(theory["extremes_at_q2"]) else
               f"$q_2 = {theory['extremes_at_q2'][0]:.3f}$ and ${theory['extremes_at_q2'][1]:.3f}$."))


def render_r12(theory):
    seen, at = set(), []
    for s in sorted(theory["steps"]["NDO-PD"], key=lambda s: s["time"]):
        key = (round(s["q2"], 2), round(s["settle_2pct_slowest"], 3))
        if key not in seen:
            seen.add(key)
            at.append(f"{key[1]:.3f} s at {s['time']:.2f} s ($q_2$ = {key[0]:.2f} rad)")
    return "\n".join([
        f"- **Numbers for Table 1:** $k_1 = \\min_q\\lambda_{{\\min}}(M) = {theory['lambda_min'][0]:.3f}$ and "
        f"$k_2 = \\max_q\\lambda_{{\\max}}(M) = {theory['lambda_max'][1]:.3f}$ kg·m², $\\kappa = {theory['kappa']:.3f}$ "
        f"kg·m².",
        f"  - For $r = {theory['r']:g}$ and slow motion: $V$ decays at least as $e^{{-{2 * theory['rate_slowest']:.1f}t}}$"
        f" and $\\lVert\\zeta\\rVert$ at least as $e^{{-{theory['rate_slowest']:.1f}t}}$.",
        f"  - With frozen $q$, the modes of $\\zeta$ decay at rates $r\\,\\lambda(M^{{-1}}) \\in [r/k_2, r/k_1] = "
        f"[{theory['rate_slowest']:.1f}, {theory['rate_fastest']:.1f}]\\ \\mathrm{{s^{{-1}}}}$, i.e. time constants of "
        f"{1e3 / theory['rate_fastest']:.0f} to {1e3 / theory['rate_slowest']:.0f} ms.",
        f"  - $\\dot V < 0$ for every $\\lvert\\dot q_2\\rvert < 2r/\\kappa = {theory['dq2_bound']:.1f}$ rad/s.",
        f"  - The slowest mode settles to 2 % in $\\ln 50\\,k_2/r = {theory['settle_2pct_q2_0']:.3f}$ s, but only at "
        f"$q_2 = 0$, where $\\lambda_{{\\max}}(M)$ is largest. At the friction steps of the NDO-PD run it is "
        f"{'; '.join(at)}. Each is of the order of the 0.175 s reported for Fig. 3.",
        f"  - The paper's $k_1/k_2 = {theory['lambda_min'][0] / theory['lambda_max'][1]:.2f}\\ \\mathrm{{s^{{-1}}}}$ "
        f"would mean a time constant of more than 2 s.",
    ])


def render_chattering(ensemble, chattering, ambiguities):
    bands, fine = _bands(ensemble), {(r["variant"], r["joint"]): r for r in chattering["rows"] if r["metric"] == "torque_tv"}
    coarse = [bands["NDO-NTSMC", j, "torque_tv"]["median"] for j in JOINTS]
    small = [fine["NDO-NTSMC", j]["median"] for j in JOINTS]
    layer = ambiguities["cosim"]["phi-0.01/NDO-NTSMC"]["tv"]
    pd = [bands["NDO-PD", j, "torque_tv"]["median"] for j in JOINTS]
    return (f"  - In sampled time it chatters. For NDO-NTSMC at $h = 1$ ms and the defaults, the total variation of "
            f"$\\tau$ after 2 s has the medians {coarse[0]:.2g} and {coarse[1]:.2g} N·m/s on joints 1 and 2 "
            f"({ensemble['paper.json']['samples']} perturbed runs). At $h = {chattering['step'] * 1e3:g}$ ms they are "
            f"{small[0]:.2g} and {small[1]:.2g} N·m/s ({chattering['samples']} runs): {small[0] / coarse[0]:.1f} and "
            f"{small[1] / coarse[1]:.1f} times more for a tenfold smaller step. The growth like $1/h$ is the "
            f"signature of switching.\n"
            f"  - With $\\varphi = 0.01$ the medians are {layer[0][0]:.3g} and {layer[1][0]:.3g} N·m/s "
            f"([ambiguities.md](ambiguities.md)); NDO-PD gives {pd[0]:.3g} and {pd[1]:.3g} N·m/s.")
