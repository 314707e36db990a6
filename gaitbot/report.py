"""One self-contained HTML page about a run folder (``gaitbot report RUN``).

    from gaitbot.report import write_report
    write_report("runs/thesis-1-s0")          # → runs/thesis-1-s0/report.html

The page holds everything inline (figures as base64 PNG, the video as a base64 data URI),
so it can be mailed or attached to an issue as one file:

* the run: model, seed, generations done, best fitness (kind and version), versions;
* the configuration: GA settings, evaluation settings, the body as a table, config.json;
* fitness per generation (best, mean, best so far) from history.csv;
* the best gait's video: the run's own ``best.mp4``/``best.gif`` if evolve rendered one,
  otherwise rendered now from best.json (needs OpenGL; the page says why when it cannot);
* the best gait's angle table, as a chart (one line per joint over a cycle) and as a table;
* the best gait's fitness terms (every number best.json's provenance records), the best
  agent's terms per generation from lineage.jsonl, and its torso height and pitch over the
  evaluation, replayed in the twin.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gaitbot.errors import GaitbotError
from gaitbot.evolve.repertoire import HEATMAP, load_meta, read_archive
from gaitbot.evolve.replay import recorded_note
from gaitbot.evolve.run import CONFIG, RunFolderError, load_config, read_history, read_lineage
from gaitbot.files import write_text_atomic
from gaitbot.gait import Gait, GaitError
from gaitbot.gait_transfer import TRANSFER_PNG, read_transfer_summary
from gaitbot.twin import render
from gaitbot.twin.morphology import Morphology
from gaitbot.twin.render import trace
from gaitbot.twin.trials import Damage

REPORT = "report.html"
VIDEO_NAMES = ("best.mp4", "best.gif")
MAX_VIDEO_BYTES = 30 * 1024 * 1024  # a page above this is not "one file to mail"


class ReportError(GaitbotError):
    """The run folder cannot be reported on; the message says what is missing."""


# --- reading the run -------------------------------------------------------------------

def _lineage_best(run_dir: Path) -> list[dict[str, Any]]:
    """The rank-1 agent of every generation, with its generation number."""
    out = []
    for rec in read_lineage(run_dir):
        try:
            best = rec["agents"][0]
            out.append({"generation": rec["generation"], "fitness": best["fitness"], **best["extras"]})
        except (KeyError, IndexError, TypeError):
            continue
    return out


# --- figures ---------------------------------------------------------------------------

def _figure(width_in: float, height_in: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _png_uri(fig) -> str:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def fitness_figure(rows: Sequence[Mapping[str, float]], *, ylabel: str) -> str:
    """Best, mean and best-so-far per generation, as a PNG data URI."""
    from matplotlib.ticker import MaxNLocator

    fig = _figure(7.5, 3.6)
    ax = fig.add_subplot(1, 1, 1)
    g = [r["generation"] + 1 for r in rows]  # shown 1-based, as every user-facing generation number
    for key, label, style in (("best", "best of generation", dict(lw=1.3, color="C0")),
                              ("mean", "mean of generation", dict(lw=0.9, color="C1", alpha=0.8)),
                              ("best_so_far", "best so far", dict(lw=0.9, ls="--", color="0.35"))):
        if rows and key in rows[0]:
            ax.plot(g, [r[key] for r in rows], label=label, **style)
    ax.set_xlabel("generation")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8, frameon=False)
    return _png_uri(fig)


def angles_figure(angles_deg: np.ndarray, joints: Sequence[str], pose_s: float) -> str:
    """The gait's angle table, (n_poses, n_joints) degrees: one step line per joint over two cycles."""
    angles = np.asarray(angles_deg, dtype=float)
    legs: dict[str, list[int]] = {}
    for j, name in enumerate(joints):
        legs.setdefault(name.split("_", 1)[0], []).append(j)
    fig = _figure(7.5, 1.4 + 1.1 * len(legs))
    n_poses = angles.shape[0]
    t = np.arange(2 * n_poses + 1) * pose_s
    for k, (leg, cols) in enumerate(legs.items()):
        ax = fig.add_subplot(len(legs), 1, k + 1)
        for c in cols:
            y = np.concatenate([angles[:, c], angles[:, c], angles[-1:, c]])
            ax.step(t, y, where="post", lw=1.4, label=joints[c].split("_", 1)[1])
        ax.axhline(180, color="0.6", lw=0.6, ls=":")
        ax.set_ylim(105, 255)
        ax.set_yticks([110, 180, 250])
        ax.set_ylabel(leg, rotation=0, ha="right", va="center")
        ax.axvline(n_poses * pose_s, color="0.7", lw=0.6)
        ax.legend(loc="upper right", fontsize=7, frameon=False, ncol=len(cols))
        ax.grid(alpha=0.25)
        if k < len(legs) - 1:
            ax.set_xticklabels([])
    ax.set_xlabel("time (s), two cycles; angles in degrees (180 = straight down)")
    return _png_uri(fig)


def trace_figure(tr) -> str:
    """Torso height and pitch over time from a ``gaitbot.twin.render.Trace``."""
    fig = _figure(7.5, 3.8)
    ax1 = fig.add_subplot(2, 1, 1)
    ax1.plot(tr.t_s, tr.height_m, lw=1.0, color="C2")
    ax1.set_ylabel("torso height (m)")
    ax1.grid(alpha=0.3)
    ax1.set_xticklabels([])
    ax2 = fig.add_subplot(2, 1, 2)
    ax2.plot(tr.t_s, tr.pitch_deg, lw=1.0, color="C3", label="pitch")
    ax2.plot(tr.t_s, tr.tilt_deg, lw=0.8, color="0.4", alpha=0.8, label="tilt from upright")
    ax2.set_ylabel("degrees")
    ax2.set_xlabel("time (s)")
    ax2.grid(alpha=0.3)
    ax2.legend(loc="upper right", fontsize=8, frameon=False)
    return _png_uri(fig)


def numeric_terms(rows: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> list[str]:
    """The ``keys`` that some row holds as a number (not a flag): the terms a figure can plot."""
    return [k for k in keys if any(isinstance(r.get(k), (int, float)) and not isinstance(r.get(k), bool)
                                   for r in rows)]


def terms_figure(best_rows: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> str | None:
    """The best agent's numeric terms per generation, one small panel each."""
    from matplotlib.ticker import MaxNLocator

    keys = numeric_terms(best_rows, keys)
    if not keys:
        return None
    cols = 2
    rows = math.ceil(len(keys) / cols)
    fig = _figure(7.5, 1.6 * rows + 0.4)
    g = [r["generation"] + 1 for r in best_rows]
    for k, key in enumerate(keys):
        ax = fig.add_subplot(rows, cols, k + 1)
        y = [r.get(key) if isinstance(r.get(key), (int, float)) else np.nan for r in best_rows]
        ax.plot(g, np.asarray(y, dtype=float), lw=1.0, color=f"C{k % 10}")
        ax.set_title(key, fontsize=8)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    return _png_uri(fig)


# --- the page --------------------------------------------------------------------------

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:60rem;margin:2rem auto;
padding:0 1rem;color:#222;line-height:1.45}
h1{font-size:1.5rem;margin-bottom:.2rem} h2{font-size:1.15rem;margin-top:2rem;border-bottom:1px solid #ddd}
table{border-collapse:collapse;font-size:.88rem;margin:.5rem 0} td,th{border:1px solid #ddd;padding:.2rem .5rem;
text-align:left} th{background:#f4f4f4} td.n{text-align:right;font-variant-numeric:tabular-nums}
pre{background:#f7f7f7;padding:.6rem;overflow:auto;font-size:.78rem} img,video{max-width:100%}
.muted{color:#777;font-size:.85rem} .genome{font-family:monospace;overflow-wrap:anywhere;word-break:break-all}
"""


def _e(x: Any) -> str:
    return html.escape(str(x))


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return ", ".join(_fmt(x) for x in v)
    if isinstance(v, Mapping):
        return json.dumps(v)
    return str(v)


def _kv_table(d: Mapping[str, Any]) -> str:
    rows = "".join(f"<tr><th>{_e(k)}</th><td>{_e(_fmt(v))}</td></tr>" for k, v in d.items())
    return f"<table>{rows}</table>"


def _body_table(morph: Mapping[str, Any]) -> str:
    if "joints" in morph:  # an imported body (gaitbot.twin.body): its joints and their gait grids
        head = "<tr><th>joint</th><th>range about the reference pose (°)</th><th>gait grid (°)</th></tr>"
        rows = [f"<tr><td>{_e(j['name'])}</td><td>{_e(_fmt(j['limit_deg']))}</td><td>{_e(_fmt(j['grid_deg']))}</td></tr>"
                for j in morph["joints"]]
        return f"<p>imported from {_e(morph.get('mjcf', ''))}</p><table>{head}{''.join(rows)}</table>"
    head = "<tr><th>leg</th><th>attach (m)</th><th>segment</th><th>size x·y·z (m)</th><th>mass (kg)</th></tr>"
    rows = [f"<tr><td>torso</td><td></td><td></td><td>{_e(_fmt(morph['torso']['size_m']))}</td>"
            f"<td class=n>{_e(_fmt(morph['torso']['mass_kg']))}</td></tr>"]
    for leg in morph.get("legs", []):
        for k, seg in enumerate(leg["segments"]):
            rows.append(f"<tr><td>{_e(leg['name']) if k == 0 else ''}</td>"
                        f"<td>{_e(_fmt(leg['attach_m'])) if k == 0 else ''}</td><td>{_e(seg['name'])}</td>"
                        f"<td>{_e(_fmt(seg['size_m']))}</td><td class=n>{_e(_fmt(seg['mass_kg']))}</td></tr>")
    return f"<table>{head}{''.join(rows)}</table>"


def _angle_table(gait) -> str:
    head = "<tr><th>pose</th>" + "".join(f"<th>{_e(j)}</th>" for j in gait.joints) + "</tr>"
    rows = "".join("<tr><td>" + str(p) + "</td>" + "".join(f"<td class=n>{a:g}</td>" for a in row) + "</tr>"
                   for p, row in enumerate(gait.angles_deg.tolist()))
    return f"<table>{head}{rows}</table>"


def _video_html(run_dir: Path, gait, morph, *, video: bool, video_s: float, damage=None,
                servo_params=None, on_step: Callable[[str], None] | None = None) -> str:
    for name in VIDEO_NAMES:
        path = run_dir / name
        if path.exists():
            return _embed_video(path.read_bytes(), path.suffix, f"{name} from the run folder")
    if not video:
        return "<p class=muted>video left out (--no-video)</p>"
    if gait is None or morph is None:
        return "<p class=muted>no best gait yet, so no video</p>"

    problem = render.gl_problem()
    if problem:
        return f"<p class=muted>no video: {_e(problem)}</p>"

    suffix = ".mp4" if shutil.which("ffmpeg") else ".gif"
    if on_step is not None:
        on_step(f"rendering {video_s:g} s of the best gait ({suffix[1:]})")
    with tempfile.TemporaryDirectory() as tmp:
        out = render.render_gait(morph, gait, Path(tmp) / f"best{suffix}", duration_s=video_s, damage=damage,
                                 servo_params=servo_params)
        data = out.read_bytes()
    return _embed_video(data, suffix, f"rendered for this report, first {video_s:g} s of best.json")


def _embed_video(data: bytes, suffix: str, caption: str) -> str:
    if len(data) > MAX_VIDEO_BYTES:
        return f"<p class=muted>video of {len(data) / 1e6:.1f} MB left out (over {MAX_VIDEO_BYTES / 1e6:.0f} MB)</p>"
    b64 = base64.b64encode(data).decode("ascii")
    if suffix.lower() == ".mp4":
        tag = (f'<video controls loop muted autoplay playsinline src="data:video/mp4;base64,{b64}"></video>')
    else:
        tag = f'<img alt="best gait" src="data:image/gif;base64,{b64}">'
    return f"{tag}<p class=muted>{_e(caption)}</p>"


def build_report(run_dir: str | os.PathLike, *, video: bool = True, video_s: float = 10.0,
                 trace_gait: bool = True, on_note: Callable[[str], None] | None = None,
                 on_step: Callable[[str], None] | None = None) -> str:
    """The HTML text of the report on ``run_dir`` (see the module docstring). ``on_note``
    gets the replay's version note (``evolve.replay.recorded_note``) when there is one;
    ``on_step`` a line before each slow step (the video, the torso's replay)."""
    run_dir = Path(run_dir)
    run = _read_run(run_dir)
    config, evaluation, gait, morph = run["config"], run["evaluation"], run["gait"], run["morph"]
    title = f"gaitbot run {run_dir.name}"
    parts = [f"<!doctype html><html><head><meta charset=utf-8><title>{_e(title)}</title>"
             f"<style>{_CSS}</style></head><body><h1>{_e(title)}</h1>", _summary_html(run_dir, run, on_note)]

    parts.append("<h2>Fitness per generation</h2>")
    if run["rows"]:
        ylabel = {"distance": "distance travelled (m)", "forward": "forward distance (m)",
                  "walk": "walk score (m)", "robot": "distance up to a trip (m)"}.get(run["kind"], str(run["kind"]))
        parts.append(f'<img alt="fitness per generation" src="{fitness_figure(run["rows"], ylabel=ylabel)}">')
    else:
        parts.append("<p class=muted>no generation finished yet</p>")

    parts.append("<h2>Best gait</h2>")
    damage = run["damage"]
    if damage is not None:
        parts.append(f"<p>Evolved on a damaged body: disabled {_e(', '.join(damage.disabled) or 'none')}, "
                     f"locked {_e(', '.join(f'{j}={a:g}°' for j, a in damage.locked.items()) or 'none')}; "
                     "the video and the torso figure replay it on that body.</p>")
    servo_params = evaluation.get("servo_params")   # measured servos (evolve --robot), else catalog ones
    parts.append(_video_html(run_dir, gait, morph, video=video, video_s=video_s, damage=damage,
                             servo_params=servo_params, on_step=on_step))
    if gait is not None:
        parts.append(_gait_html(gait, morph, evaluation, damage, trace_gait=trace_gait, on_step=on_step))
    parts.append(_transfer_html(run_dir))
    parts.append(recordings_html(run_dir))
    parts.append(_terms_html(run["best_rows"]))
    parts.append(_config_html(config, evaluation, morph))
    parts.append("<p class=muted>made by gaitbot report</p></body></html>\n")
    return "".join(parts)


def _read_run(run_dir: Path) -> dict[str, Any]:
    """What the page shows, read from the run folder (config.json through ``evolve.run``)."""
    if not run_dir.is_dir():
        raise ReportError(f"{run_dir}: no such run folder")
    if not (run_dir / CONFIG).is_file():
        raise ReportError(f"{run_dir}: missing config.json; is {run_dir} a gaitbot run folder (made by gaitbot evolve)?")
    try:
        config = load_config(run_dir)
    except RunFolderError as exc:
        raise ReportError(str(exc)) from None
    evaluation = dict(config.get("evaluation") or {})
    gait = None
    if (run_dir / "best.json").exists():
        try:
            gait = Gait.load(run_dir / "best.json")
        except GaitError as exc:
            raise ReportError(f"{exc}") from None
    morph = None
    if "morphology" in evaluation:
        morph = Morphology.from_dict(evaluation["morphology"], source="config.json morphology")
    damage = None
    if isinstance(evaluation.get("damage"), Mapping) and morph is not None:
        damage = Damage.from_dict(evaluation["damage"])
        damage = damage if damage.active else None
    return {"config": config, "evaluation": evaluation, "gait": gait, "morph": morph, "damage": damage,
            "rows": read_history(run_dir), "best_rows": _lineage_best(run_dir),
            "kind": evaluation.get("fitness", "fitness")}


def _search(config: Mapping[str, Any]) -> tuple[bool, Mapping[str, Any]]:
    cmaes = config.get("algorithm") == "cmaes"  # gaitbot evolve --algorithm cmaes (docs/optimizers.md)
    return cmaes, (config.get("cmaes") if cmaes else config.get("ga")) or {}


def _summary_html(run_dir: Path, run: Mapping[str, Any], on_note: Callable[[str], None] | None) -> str:
    config, evaluation, gait = run["config"], run["evaluation"], run["gait"]
    kind, version = run["kind"], evaluation.get("fitness_version", "")
    target = _search(config)[1].get("generations", "?")
    summary = {"model": evaluation.get("model", "?"), "seed": config.get("seed"),
               "generations": f"{len(run['rows'])} of {target}", "fitness": f"{kind} ({version})" if version else kind}
    if gait is not None and gait.fitness is not None:
        g = gait.provenance.get("generation")
        summary["best fitness"] = f"{gait.fitness:.4f} (generation {'?' if g is None else g + 1} of {target})"
    summary.update({f"{k} version": v for k, v in (config.get("versions") or {}).items()})
    if gait is not None and run["morph"] is not None:
        note = recorded_note(gait, run_dir / "best.json")
        if note and on_note is not None:
            on_note(note)
        summary["replay"] = note or "same versions and twin as recorded: replays exactly"
    summary["created"] = config.get("created_utc", "")
    return _kv_table(summary)


def _gait_html(gait, morph, evaluation: Mapping[str, Any], damage, *, trace_gait: bool,
               on_step: Callable[[str], None] | None) -> str:
    parts = ["<h3>Fitness terms</h3>"]
    terms = {("fitness kind" if k == "fitness" else k): v for k, v in gait.provenance.items()
             if k not in ("run", "seed", "model", "model_file")}
    parts.append(_kv_table({"score": gait.fitness, **terms}))
    if morph is not None and trace_gait:
        duration = float(evaluation.get("duration_s", 20.0))
        if on_step is not None:
            on_step(f"replaying the best gait's {duration:g} s in the twin for the torso figure")
        tr = trace(morph, gait, duration_s=duration, damage=damage, servo_params=evaluation.get("servo_params"))
        parts.append("<h3>Torso over the evaluation (replayed in the twin)</h3>")
        parts.append(f'<img alt="torso height and pitch" src="{trace_figure(tr)}">')
        parts.append(f"<p class=muted>lowest torso {tr.height_m.min():.3f} m, largest tilt "
                     f"{tr.tilt_deg.max():.0f}°, final tilt {tr.tilt_deg[-1]:.0f}°, "
                     f"planar distance {tr.distance_m[-1]:.3f} m</p>")
        parts.append(_protections_html(morph, gait, duration, evaluation.get("servo_params"),
                                       evaluation.get("protect")))
    parts.append("<h3>Angle table</h3>")
    parts.append(f'<img alt="angle table chart" src="{angles_figure(gait.angles_deg, gait.joints, gait.pose_s)}">')
    parts.append(_angle_table(gait))
    parts.append(f"<p class=muted>each pose held {gait.pose_s:.4g} s; genome <span class=genome>{_e(gait.genome)}</span></p>")
    return "".join(parts)


def _terms_html(best_rows: Sequence[Mapping[str, Any]]) -> str:
    """The rank-1 agent's fitness and every numeric term of its evaluation, per generation."""
    if not best_rows:
        return ""
    keys = ["fitness"] + [k for k in best_rows[-1] if k not in ("generation", "fitness")]
    fig = terms_figure(best_rows, keys)
    if not fig:
        return ""
    shown = numeric_terms(best_rows, keys)
    return ("<h3>The best agent's terms per generation</h3>"
            f'<img alt="terms per generation: {_e(", ".join(shown))}" src="{fig}">')


def _config_html(config: Mapping[str, Any], evaluation: Mapping[str, Any], morph) -> str:
    cmaes, search = _search(config)
    parts = ["<h2>Configuration</h2>"]
    parts.append(("<h3>CMA-ES (cma " + _e(config.get("cma_version", "?")) + ")</h3>" if cmaes
                  else "<h3>Genetic algorithm</h3>") + _kv_table(search))
    shown = {k: v for k, v in evaluation.items() if k != "morphology"}
    parts.append("<h3>Evaluation</h3>" + _kv_table(shown))
    if morph is not None:
        parts.append(f"<h3>Body: {_e(morph.name)}, {morph.n_joints} joints, {morph.mass_kg:.3f} kg, "
                     f"servo {_e(morph.servo)}</h3>")
        parts.append(_body_table(evaluation["morphology"]))
    parts.append("<details><summary>config.json</summary><pre>"
                 f"{_e(json.dumps(config, indent=2))}</pre></details>")
    return "".join(parts)


def recordings_html(run_dir: Path) -> str:
    """Links to the run's Rerun recordings (``--record``): every ``.rrd`` in the run folder and one
    folder below (``--record RUN/evolve.rrd``, a deploy's ``--record RUN/bench/play.rrd``), each
    with the command that opens it (docs/view.md). Links are relative to the run folder."""
    found = sorted(set(run_dir.glob("*.rrd")) | set(run_dir.glob("*/*.rrd")))
    head = "<h3>Recordings (Rerun)</h3>"
    if not found:
        return (head + "<p class=muted>none in the run folder: add <code>--record "
                f"{_e(str(run_dir / 'evolve.rrd'))}</code> to evolve, simulate, deploy or adapt (docs/view.md)</p>")
    rows = "".join(f'<tr><td><a href="{_e(p.relative_to(run_dir).as_posix())}">{_e(p.relative_to(run_dir).as_posix())}'
                   f"</a></td><td>{p.stat().st_size / 1e6:.1f} MB</td><td><code>rerun {_e(str(p))}</code></td></tr>"
                   for p in found)
    return head + f"<table><tr><th>file</th><th>size</th><th>open it with</th></tr>{rows}</table>"
def _protections_html(morph, gait, duration_s: float, servo_params, protect) -> str:
    """What the robot's protections would do with the gait in the twin (docs/hardware.md, Protections)."""
    from gaitbot.protections import StallLimits
    from gaitbot.twin.protect import first_trip

    trip = first_trip(morph, gait, duration_s=duration_s, servo_params=servo_params,
                      protect=StallLimits(**protect) if protect else None)
    words = trip.words() if trip else "none trips (stall, overload), and it ends upright"
    return f"<h3>Protections</h3><p>In the twin, this gait {_e(words)}.</p>"


def _transfer_html(run_dir: Path) -> str:
    """The transfer figure of the best gait, when ``gaitbot transfer`` wrote one beside it."""
    s = read_transfer_summary(run_dir / "best.json")
    if s is None:
        return ("<h3>Transfer</h3><p class=muted>not measured: run <code>gaitbot transfer "
                f"{_e(str(run_dir / 'best.json'))}</code> (docs/transfer.md)</p>")
    out = [f"<h3>Transfer ({_e(str(s.get('suite')))}, nominal {float(s['nominal_m']):.3f} m)</h3>",
           _kv_table({"median kept": f"{s['median_kept']:.2f}", "10th percentile kept": f"{s['p10_kept']:.2f}",
                      "joint samples keeping ≥ 80 %": f"{s['share_keeping_80']:.0%}",
                      "joint samples ending upright": f"{s['share_upright']:.0%}"})]
    png = run_dir / TRANSFER_PNG
    if png.is_file():
        b64 = base64.b64encode(png.read_bytes()).decode("ascii")
        out.append(f'<img alt="distance kept per factor and over the joint samples" src="data:image/png;base64,{b64}">')
    return "".join(out)


def write_report(run_dir: str | os.PathLike, out: str | os.PathLike | None = None, *, video: bool = True,
                 video_s: float = 10.0, on_note: Callable[[str], None] | None = None,
                 on_step: Callable[[str], None] | None = None) -> Path:
    """Write the report on ``run_dir`` to ``out`` (default ``RUN/report.html``) atomically; returns
    the path. ``on_note``, ``on_step``: as ``build_report``."""
    text = build_report(run_dir, video=video, video_s=video_s, on_note=on_note, on_step=on_step)
    path = Path(out) if out is not None else Path(run_dir) / REPORT
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_text_atomic(path, text)


def write_repertoire_report(folder: str | os.PathLike, out: str | os.PathLike | None = None) -> Path:
    """FOLDER/report.html for a ``gaitbot repertoire`` folder: settings, the heat map, the 10 best elites."""
    folder = Path(folder)
    meta = load_meta(folder)
    rows = sorted(read_archive(folder), key=lambda r: -r["fitness"])
    ev = meta["evaluation"]
    title = f"gaitbot repertoire {folder.name}"
    parts = [f"<!doctype html><html><head><meta charset=utf-8><title>{_e(title)}</title>"
             f"<style>{_CSS}</style></head><body><h1>{_e(title)}</h1>",
             _kv_table({"model": ev["model"], "seed": meta["seed"], "elites": len(rows),
                        "duration_s": ev["duration_s"], "descriptors": ", ".join(meta["descriptors"]),
                        **meta["settings"]})]
    png = folder / HEATMAP
    if png.is_file():
        uri = "data:image/png;base64," + base64.b64encode(png.read_bytes()).decode("ascii")
        parts.append(f'<h2>The archive</h2><img alt="archive heat map" src="{uri}">')
    parts.append("<h2>The 10 farthest elites</h2><table><tr><th>distance (m)</th><th>direction (°)</th>"
                 "<th>lowest torso (m)</th><th>gait file</th></tr>")
    parts += [f"<tr><td>{r['fitness']:.3f}</td><td>{r['direction_deg']:+.0f}</td><td>{r['min_height_m']:.3f}</td>"
              f"<td>{_e(r['gait'])}</td></tr>" for r in rows[:10]]
    parts.append("</table></body></html>")
    path = Path(out) if out else folder / REPORT
    write_text_atomic(path, "\n".join(parts))
    return path
