"""The editor's page: the viewer's (the same script, style, shapes, forces, plots and scrubber)
with a toolbar, a timeline and the controls; its motion comes over the WebSocket."""

from __future__ import annotations

import json

from spacetime.viz.viewer import BAR, STYLE, escape_html, script_text


def editor_html(session, ws_url: str, port: int) -> str:
    config = json.dumps({"ws": ws_url}).replace("</", "<\\/")
    csp = (
        "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src data: blob:; "
        f"connect-src ws://127.0.0.1:{port}"
    )
    return _PAGE.format(
        title=escape_html(f"spacetime edit · {session.name}"),
        style=STYLE,
        bar=BAR,
        csp=csp,
        config=config,
        script=script_text(),
    )


_PAGE = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta http-equiv="Content-Security-Policy" content="{csp}">
<title>{title}</title>
<style>
{style}
#tools {{ display: flex; gap: 6px; align-items: center; padding: 4px 8px; background: #fff; border-bottom: 1px solid #dde; flex-wrap: wrap; }}
#status {{ flex: 1; min-width: 20em; color: #334; }}
#status[data-kind="solving"] {{ color: #1864ab; }}
#status[data-kind="ok"] {{ color: #2b8a3e; }}
#status[data-kind="error"] {{ color: #c92a2a; }}
#error {{ display: none; background: #fff5f5; color: #c92a2a; border-bottom: 1px solid #ffc9c9; padding: 4px 8px; }}
#view {{ flex: 1 1 55%; min-height: 220px; overflow: hidden; }}
#timeline {{ width: 100%; height: 66px; display: block; background: #fff; border-top: 1px solid #eef; cursor: pointer; }}
#controls {{ display: flex; gap: 12px; align-items: center; padding: 4px 10px; background: #fff; flex-wrap: wrap; }}
#controls input {{ width: 6em; }}
.term {{ white-space: nowrap; }}
#add-term {{ max-width: 24em; }}
.plot canvas {{ height: 120px; }}
button, select, input {{ font: inherit; }}
#info:empty {{ display: none; }}
</style>
</head>
<body>
<div id="app">
  <div id="tools">
    <button id="undo" title="Ctrl-Z">undo</button>
    <button id="redo" title="Ctrl-Shift-Z">redo</button>
    <button id="add-key" title="a pose keyframe here, from the motion">+ keyframe</button>
    <button id="add-contact" title="a contact phase around this time">+ contact</button>
    <button id="delete" title="the keyframe or phase selected on the timeline (Delete)">delete</button>
    <span>window <button id="win-auto">auto</button><button id="win-whole">whole</button></span>
    <button id="cancel" title="stop the solve in flight">cancel</button>
    <button id="save" title="the scene and the folder spacetime solve writes">save</button>
    <span id="status">starting</span>
  </div>
  <div id="error"></div>
  <div id="view"><div id="info"></div></div>
{bar}
  <canvas id="timeline"></canvas>
  <div id="controls"></div>
  <div id="plots"></div>
</div>
<script id="editor-config" type="application/json">{config}</script>
<script>{script}</script>
</body>
</html>
"""
