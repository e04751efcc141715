"""A sweep's gallery: ``index.html`` beside its points' folders.

One page, offline, no script from anywhere: the objective against the varied parameters (an SVG
drawn here), the points' motions side by side (each point's own ``viewer.html`` in a frame,
played, paused and restarted together through the viewer's messages), and the table.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

from spacetime.core.files import write_text_whole

PLAYERS = 6  # motions shown side by side at first (the page lets the user pick others)
COLOURS = ("#2563eb", "#d97706", "#059669", "#7c3aed", "#dc2626", "#0891b2", "#4d7c0f", "#be185d")


def _num(v) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v)


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def plot_svg(rows: list[dict], keys: list[str], width: int = 640, height: int = 320) -> str:
    """The objective against the first parameter (one line per value of the second, if any);
    against the point's number when the first is not a number. Failed points are hollow, red."""
    x_key = keys[0] if keys else "point"
    if not all(_num(r.get(x_key)) is not None for r in rows):
        x_key = "point"
    group_key = keys[1] if len(keys) > 1 and x_key != "point" else None
    pts = [(r, _num(r.get(x_key)), _num(r.get("objective"))) for r in rows]
    ys = [y for _, _, y in pts if y is not None]
    xs = [x for _, x, _ in pts if x is not None]
    if not xs:
        return "<p>no point to plot</p>"
    left, right, top, bottom = 70, 20, 20, 46
    x0, x1 = min(xs), max(xs)
    y0, y1 = (min(ys), max(ys)) if ys else (0.0, 1.0)
    if x1 == x0:
        x0, x1 = x0 - 0.5, x1 + 0.5
    if y1 == y0:
        y0, y1 = y0 - 0.5 * (abs(y0) or 1), y1 + 0.5 * (abs(y1) or 1)
    pad = 0.05 * (y1 - y0)
    y0, y1 = y0 - pad, y1 + pad

    def X(x):
        return left + (x - x0) / (x1 - x0) * (width - left - right)

    def Y(y):
        return height - bottom - (y - y0) / (y1 - y0) * (height - top - bottom)

    out = [f'<svg id="plot" viewBox="0 0 {width} {height}" width="{width}" height="{height}" role="img">']
    out.append(
        f'<rect x="{left}" y="{top}" width="{width - left - right}" height="{height - top - bottom}" class="frame"/>'
    )
    for i in range(5):
        yv = y0 + (y1 - y0) * i / 4
        xv = x0 + (x1 - x0) * i / 4
        out.append(f'<text x="{left - 6}" y="{Y(yv) + 4:.1f}" text-anchor="end">{yv:.4g}</text>')
        out.append(f'<text x="{X(xv):.1f}" y="{height - bottom + 16}" text-anchor="middle">{xv:.4g}</text>')
    out.append(
        f'<text x="{(left + width - right) / 2}" y="{height - 8}" text-anchor="middle">{html.escape(x_key)}</text>'
    )
    out.append(
        f'<text x="14" y="{(top + height - bottom) / 2}" transform="rotate(-90 14 {(top + height - bottom) / 2})" text-anchor="middle">objective</text>'
    )
    groups: dict = {}
    for r, x, y in pts:
        groups.setdefault(r.get(group_key) if group_key else None, []).append((r, x, y))
    legend = []
    for g, (gv, members) in enumerate(groups.items()):
        colour = COLOURS[g % len(COLOURS)]
        line = [
            (x, y) for r, x, y in sorted(members, key=lambda m: m[1]) if y is not None and r.get("status") == "solved"
        ]
        if len(line) > 1:
            d = " ".join(f"{'M' if k == 0 else 'L'}{X(x):.1f},{Y(y):.1f}" for k, (x, y) in enumerate(line))
            out.append(f'<path d="{d}" stroke="{colour}" class="series"/>')
        for r, x, y in members:
            if x is None:
                continue
            ok = r.get("status") == "solved"
            yy = Y(y) if y is not None else height - bottom - 4
            title = html.escape(f"{r.get('folder') or 'p' + str(r['point'])}: {r.get('status')}, objective {_fmt(y)}")
            fill = colour if ok else "none"
            stroke = colour if ok else "#dc2626"
            out.append(
                f'<circle cx="{X(x):.1f}" cy="{yy:.1f}" r="4.5" fill="{fill}" stroke="{stroke}" '
                f'data-point="{r["point"]}" class="dot"><title>{title}</title></circle>'
            )
        if group_key:
            legend.append(f'<span style="color:{colour}">● {html.escape(group_key)} = {html.escape(_fmt(gv))}</span>')
    out.append("</svg>")
    return "\n".join(out) + (f'<div class="legend">{" ".join(legend)}</div>' if legend else "")


def chosen(rows: list[dict], k: int = PLAYERS) -> list[int]:
    """The points shown at first: up to ``k`` solved ones spread evenly over the sweep."""
    ok = [r["point"] for r in rows if r.get("status") == "solved" and r.get("folder")]
    if len(ok) <= k:
        return ok
    return [ok[round(i * (len(ok) - 1) / (k - 1))] for i in range(k)]


_STYLE = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 18px; color: #111; }
h1 { font-size: 20px; margin: 0 0 4px; } .muted { color: #555; }
svg text { font-size: 11px; fill: #333; } .frame { fill: none; stroke: #bbb; }
.series { fill: none; stroke-width: 1.5; } .dot { cursor: pointer; } .legend span { margin-right: 14px; }
#players { display: grid; grid-template-columns: repeat(auto-fill, minmax(360px, 1fr)); gap: 10px; margin: 10px 0; }
#players figure { margin: 0; border: 1px solid #ddd; } #players iframe { width: 100%; height: 300px; border: 0; display: block; }
#players figcaption { padding: 3px 6px; font-size: 12px; background: #f5f5f5; }
table { border-collapse: collapse; font-size: 12px; } td, th { border-bottom: 1px solid #eee; padding: 2px 8px; text-align: right; }
th { position: sticky; top: 0; background: #fff; } tr.failed td { color: #b91c1c; } tr.shown td { background: #eef4ff; }
button { margin-right: 6px; }
"""

_SCRIPT = """
const rows = JSON.parse(document.getElementById("rows").textContent);
const players = document.getElementById("players");
const byPoint = new Map(rows.map((r) => [r.point, r]));
let shown = JSON.parse(document.getElementById("shown").textContent);
function frames() { return Array.from(players.querySelectorAll("iframe")); }
function post(msg) { for (const f of frames()) f.contentWindow && f.contentWindow.postMessage(msg, "*"); }
const figures = new Map(); // point: its figure (kept while shown: a toggle reloads no other motion)
function figure(r) {
  const fig = document.createElement("figure");
  const fr = document.createElement("iframe");
  fr.src = r.folder + "/viewer.html";
  fr.title = r.folder;
  const cap = document.createElement("figcaption");
  cap.textContent = r.folder + ": " + r.caption;
  fig.append(fr, cap);
  return fig;
}
function draw() {
  for (const [p, fig] of figures) {
    if (!shown.includes(p)) {
      fig.remove();
      figures.delete(p);
    }
  }
  for (const p of shown) {
    const r = byPoint.get(p);
    if (!r || !r.folder || figures.has(p)) continue;
    const fig = figure(r);
    figures.set(p, fig);
    players.append(fig);
  }
  for (const tr of document.querySelectorAll("tbody tr")) tr.classList.toggle("shown", shown.includes(Number(tr.dataset.point)));
}
function toggle(p) {
  const r = byPoint.get(p);
  if (!r || !r.folder) return;
  shown = shown.includes(p) ? shown.filter((q) => q !== p) : [...shown, p];
  draw();
}
document.getElementById("play").onclick = () => post({ spacetime: "play" });
document.getElementById("pause").onclick = () => post({ spacetime: "pause" });
document.getElementById("restart").onclick = () => { post({ spacetime: "time", t: 0 }); post({ spacetime: "play" }); };
for (const c of document.querySelectorAll(".dot")) c.addEventListener("click", () => toggle(Number(c.dataset.point)));
for (const tr of document.querySelectorAll("tbody tr")) tr.addEventListener("click", () => toggle(Number(tr.dataset.point)));
draw();
window.gallery = { shown: () => shown.slice(), toggle, post };
"""


def write_gallery(path: Path, name: str, keys: list[str], rows: list[dict]) -> Path:
    """index.html of a sweep's rows (each with "point", "folder", its parameters, "status" …)."""
    path = Path(path)
    solved = sum(r.get("status") == "solved" for r in rows)
    cols = [
        "folder",
        *keys,
        "status",
        "objective",
        "iterations",
        "seconds",
        "start",
        "check",
        "replay_max_relative_defect",
    ]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = []
    for r in rows:
        cls = "" if r.get("status") == "solved" else ' class="failed"'
        cells = []
        for c in cols:
            v = r.get(c)
            if c == "folder" and v:
                cells.append(f'<td><a href="{html.escape(v)}/viewer.html">{html.escape(v)}</a></td>')
            elif c == "replay_max_relative_defect" and _num(v) is not None:
                cells.append(f"<td>{100 * v:.3g} %</td>")
            else:
                cells.append(f"<td>{html.escape(_fmt(v))}</td>")
        body.append(f'<tr data-point="{r["point"]}"{cls}>{"".join(cells)}</tr>')
    data = [
        {
            "point": r["point"],
            "folder": r.get("folder") or "",
            "caption": ", ".join(f"{k} = {_fmt(r.get(k))}" for k in keys)
            + f" — {r.get('status')}, J = {_fmt(r.get('objective'))}",
        }
        for r in rows
    ]
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; frame-src file: 'self'">
<title>{html.escape(name)}: sweep</title>
<style>{_STYLE}</style></head><body>
<h1>{html.escape(name)}: {len(rows)} points</h1>
<p class="muted">{solved} solved, {len(rows) - solved} not; varied: {html.escape(", ".join(keys))}. Click a point
(in the plot or the table) to show or hide its motion.</p>
{plot_svg(rows, keys)}
<p><button id="play">▶ play all</button><button id="pause">❚❚ pause all</button><button id="restart">⟲ restart together</button></p>
<div id="players"></div>
<table><thead><tr>{head}</tr></thead><tbody>
{chr(10).join(body)}
</tbody></table>
<script type="application/json" id="rows">{_script_json(data)}</script>
<script type="application/json" id="shown">{_script_json(chosen(rows))}</script>
<script>{_SCRIPT}</script>
</body></html>
"""
    return write_text_whole(path, page)


def _script_json(o) -> str:
    return json.dumps(o).replace("<", "\\u003c")
