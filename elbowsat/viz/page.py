"""The report page: meshcat's viewer, the scene, and the run's plots on one time cursor, in one file.

The page holds, inline: meshcat's viewer (``meshcat/viewer/dist/main.min.js``), uPlot 1.6
(``assets/uPlot.iife.min.js``, MIT, see ``assets/uPlot.LICENSE``) with its CSS, the page's own
script and style (``assets/report.js``, ``assets/report.css``), and one payload: the drawing
commands and the plots' data, gzip-compressed and base64-encoded. It loads nothing from the
network.

The payload is a byte buffer and a manifest. Each drawing command is meshcat's own msgpack
message, split where a mesh file's content would be; each distinct mesh is stored once in the
buffer, however many robots use it, and spliced back into every command that needs it. The
browser inflates the buffer (``DecompressionStream``), runs the commands in the order they were
drawn, then loads the animation and applies ``#t=`` — so the animation always finds its meshes,
however heavy the page.
"""

from __future__ import annotations

import base64
import gzip
import hashlib
import html
import importlib.resources
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from elbowsat._io import atomic_write
from elbowsat.sim.result import SimulationResult
from elbowsat.viz.report import report_data

__all__ = ["pack_commands", "write_page"]

#: Strings or byte strings longer than this inside a command are stored once and shared.
_SHARED_BYTES = 2048


def write_page(
    path: Path,
    commands: Sequence[dict[str, Any]],
    title: str,
    runs: Sequence[tuple[str, SimulationResult]],
    *,
    speed: float,
    loop: bool,
) -> Path:
    """Write the report page to ``path`` (atomically), and nothing else.

    Args:
        path: The page's file.
        commands: meshcat's drawing commands, lowered (``command.lower()``), in drawing order.
        title: The page's title.
        runs: The runs by label, as drawn, for the plots.
        speed: Playback speed (1 is real time).
        loop: Whether playback repeats.

    Returns:
        ``path``.
    """
    buffer, manifest = pack_commands(commands)
    report = report_data(runs, title, speed=speed, loop=loop).encode("utf-8")
    manifest["report"] = [len(buffer), len(report)]
    payload = base64.b64encode(gzip.compress(bytes(buffer) + report, compresslevel=6, mtime=0)).decode("ascii")
    page = _TEMPLATE.format(
        title=html.escape(f"{title} · elbowsat replay"),
        heading=html.escape(title),
        uplot_css=_asset("uPlot.min.css"),
        css=_asset("report.css"),
        meshcat_js=_meshcat_js(),
        uplot_js=_asset("uPlot.iife.min.js"),
        manifest=json.dumps(manifest, separators=(",", ":")),
        payload=payload,
        js=_asset("report.js"),
    )
    return atomic_write(path, lambda handle: handle.write(page.encode("utf-8")))


def pack_commands(commands: Sequence[dict[str, Any]]) -> tuple[bytearray, dict[str, Any]]:
    """Meshcat's commands as one buffer, with every large string (a mesh file) stored once.

    Returns:
        The buffer and the manifest ``{"commands": [[[offset, length], ...], ...]}``: each command
        is the concatenation of its segments of the buffer, a valid msgpack message.
    """
    import umsgpack

    buffer = bytearray()
    shared: dict[bytes, list[int]] = {}  # digest → [offset, length] of the packed value
    manifest: list[list[list[int]]] = []
    for command in commands:
        values: list[bytes] = []
        marked = _mark(command, values)
        packed = umsgpack.packb(marked)
        segments: list[list[int]] = []
        markers = [umsgpack.packb(_marker(k)) for k in range(len(values))]
        cut = 0
        for start, k in sorted((packed.index(marker), k) for k, marker in enumerate(markers)):
            segments.append([len(buffer), start - cut])
            buffer += packed[cut:start]
            digest = hashlib.sha256(values[k]).digest()
            if digest not in shared:
                shared[digest] = [len(buffer), len(values[k])]
                buffer += values[k]
            segments.append(shared[digest])
            cut = start + len(markers[k])
        segments.append([len(buffer), len(packed) - cut])
        buffer += packed[cut:]
        manifest.append([s for s in segments if s[1]])
    return buffer, {"commands": manifest}


def _marker(k: int) -> str:
    return f"\x00elbowsat-shared-{k}\x00"


def _mark(value: Any, values: list[bytes]) -> Any:
    """A copy of ``value`` with every large string replaced by a marker; the packed originals go to ``values``."""
    import umsgpack

    if isinstance(value, dict):
        return {key: _mark(item, values) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_mark(item, values) for item in value]
    size = len(value.data) if isinstance(value, umsgpack.Ext) else len(value) if isinstance(value, str | bytes) else 0
    if size > _SHARED_BYTES:
        values.append(umsgpack.packb(value))
        return _marker(len(values) - 1)
    return value


def _asset(name: str) -> str:
    return (importlib.resources.files("elbowsat.viz") / "assets" / name).read_text(encoding="utf-8")


def _meshcat_js() -> str:
    import meshcat

    return (Path(os.path.dirname(meshcat.__file__)) / "viewer" / "dist" / "main.min.js").read_text(encoding="utf-8")


_TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="elbowsat replay">
<title>{title}</title>
<style>{uplot_css}</style>
<style>{css}</style>
</head>
<body>
<main id="report">
  <section id="scene"><div id="viewer"></div></section>
  <section id="side">
    <header><h1>{heading}</h1>
      <div id="bar">
        <button id="play" type="button" title="play / pause (space)">&#9654;</button>
        <input id="scrub" type="range" min="0" max="1" step="0.001" value="0" aria-label="time">
        <output id="clock">t = 0.000 s</output>
        <label id="joint-choice" hidden>joint <select id="joint"></select></label>
      </div>
      <p id="status">loading…</p>
    </header>
    <div id="charts"></div>
  </section>
</main>
<script>{meshcat_js}</script>
<script>{uplot_js}</script>
<script type="application/json" id="elbowsat-manifest">{manifest}</script>
<script type="application/octet-stream" id="elbowsat-payload">{payload}</script>
<script>{js}</script>
</body>
</html>
"""
