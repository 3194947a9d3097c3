"""What the live scope (cosim.results.live) shows of the paper's study: per joint q against q_d, the
torques, the observer's estimate against the true friction, and a stick drawing of a planar arm
(angles from the horizontal, each joint's angle relative to the link before, as the paper's arm and
examples/arms/ give them) from q, with the reference pose q_d dashed.
"""
import json
from pathlib import Path

#: f(ctx, width, height, v) of the page: v maps each signal to its latest value; __LINKS__, __Q__, __QD__ are filled in.
DRAWING = """
const links = __LINKS__, q = __Q__, qd = __QD__, reach = links.reduce((a, b) => a + b, 0);
const s = 0.45 * Math.min(width, height) / reach, x0 = width / 2, y0 = height / 2;
function arm(names, style, dash) {
  let x = x0, y = y0, angle = 0;
  ctx.strokeStyle = style; ctx.fillStyle = style; ctx.lineWidth = dash.length ? 2 : 6; ctx.setLineDash(dash);
  ctx.beginPath(); ctx.moveTo(x, y);
  links.forEach((l, i) => { angle += v[names[i]]; x += s * l * Math.cos(angle); y -= s * l * Math.sin(angle);
                            ctx.lineTo(x, y); });
  ctx.stroke(); ctx.setLineDash([]);
  if (!dash.length) { ctx.beginPath(); ctx.arc(x0, y0, 7, 0, 2 * Math.PI); ctx.fill(); }
}
ctx.fillStyle = "#888"; ctx.fillRect(x0 - 30, y0 + 8, 60, 6);
ctx.font = "13px sans-serif"; ctx.fillStyle = "#222";
ctx.fillText("arm: q (solid), q_d (dashed)", 8, 18);
arm(qd, "#d62728", [6, 4]);
arm(q, "#1f77b4", []);
"""


def joints(columns, name):
    """The elements name[1], name[2], ... that are recorded (or the name itself, a scalar)."""
    elements = [c for c in columns if c.startswith(name + "[")]
    return elements or ([name] if name in columns else [])


def offer(settings, run):
    """The plots and the drawing of the analysis's live_signals (cosim.results.analysis)."""
    columns = [f"{c}.{v}" for c, v in run.structure.recorded]
    q, qd = joints(columns, settings["position"]), joints(columns, settings["reference"])
    plots = [{"title": f"joint {i}: {a} and {b} [rad]", "signals": [a, b]} for i, (a, b) in enumerate(zip(q, qd), 1)]
    if settings.get("torque"):
        plots.append({"title": f"torque {settings['torque']} [N.m]", "signals": joints(columns, settings["torque"])})
    estimate, friction = (joints(columns, settings.get(k, "")) for k in ("estimate", "disturbance"))
    if estimate and friction:
        plots.append({"title": "observer: estimate against the true friction [N.m]",
                      "signals": [s for pair in zip(estimate, friction) for s in pair]})
    links = link_lengths(run, settings["position"].split(".", 1)[0], len(q))
    drawing = None
    if links and len(qd) == len(q):
        source = (DRAWING.replace("__LINKS__", json.dumps(links)).replace("__QD__", json.dumps(qd))
                  .replace("__Q__", json.dumps(q)))
        drawing = {"source": source, "signals": q + qd}
    return {"plots": plots, "drawing": drawing}


def link_lengths(run, component, n):
    """The link lengths of a planar arm: the plant's parameters l1 .. ln, else the "a" of the joints of its
    arm description (build option "arm", JSON) when every twist is 0; None otherwise (no drawing)."""
    spec = run.system.components.get(component)
    if spec is None or n == 0:
        return None
    lengths = [spec.parameters.get(f"l{i}") for i in range(1, n + 1)]
    if all(isinstance(v, (int, float)) for v in lengths):
        return [float(v) for v in lengths]
    arm = spec.options.get("arm")
    try:
        described = json.loads(Path(arm).read_text(encoding="utf-8"))["joints"] if arm else None
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if described and len(described) == n and all(not j.get("alpha") and not j.get("d") for j in described):
        return [float(j.get("a", 0.0)) for j in described]
    return None
