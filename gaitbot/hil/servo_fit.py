"""Bench logs in, a servo file out (``gaitbot identify --bench BASE --log LOG ... --out NAME.servo.toml``).

    from gaitbot.hil.servo_fit import identify_servo
    from gaitbot.twin.bench import read_bench_log
    logs = [read_bench_log(p) for p in paths]           # BAM JSON logs, or CSVs with their bench
    result = identify_servo("xl330-m288", logs, out="calibration/servos/xl330.servo.toml")

The fit is ``gaitbot.twin.bench.fit_bench`` (every log at its own gain, supply and load, all
together); held-out logs (``checks``) are replayed with the fitted figures only. The servo
file (``gaitbot.servo.servo_file``) records the figures, the fitted fields, every log with its
bench and its error before and after; ``NAME.servo.png`` beside it draws, per log, the goal,
the measured angle and both replays.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from gaitbot.files import write_bytes_atomic
from gaitbot.servo.catalog import ServoModel
from gaitbot.servo.servo_file import LogRecord, Provenance, default_name, file_base, get_servo, write_servo_file
from gaitbot.twin.bench import DEFAULT_FIT, FIT_MAX_EVALS, BenchFit, BenchLog, fit_bench, log_mae_rad, run_bench


@dataclass(frozen=True)
class ServoFitResult:
    """The fit, the held-out logs' errors (rad, before and after), and the files written."""

    fit: BenchFit
    check_mae_initial_rad: tuple[float, ...]
    check_mae_rad: tuple[float, ...]
    servo_file: Path | None
    plot: Path | None


def _record(log: BenchLog, base: ServoModel, before: float, after: float, held_out: bool) -> LogRecord:
    return LogRecord(path=log.path, kp=float(log.kp if log.kp is not None else base.default_kp),
                     vin_v=float(log.vin_v if log.vin_v is not None else base.physics.supply_v),
                     mass_kg=float(log.pendulum.mass_kg), arm_mass_kg=float(log.pendulum.arm_mass_kg),
                     length_m=float(log.pendulum.length_m), mae_before_mrad=round(1000 * before, 3),
                     mae_after_mrad=round(1000 * after, 3), held_out=held_out)


def plot_path(servo_file: str | os.PathLike) -> Path:
    """``dir/NAME.servo.toml`` → ``dir/NAME.servo.png``."""
    p = Path(servo_file)
    return p.with_name(default_name(p) + ".servo.png")


def identify_servo(base: str | ServoModel, logs: Sequence[BenchLog], *, checks: Sequence[BenchLog] = (),
                   fields: Sequence[str] = DEFAULT_FIT, max_evals: int = FIT_MAX_EVALS,
                   out: str | os.PathLike | None = None, name: str | None = None, command: str = "",
                   progress: Callable[[int, float], None] | None = None) -> ServoFitResult:
    """Fit ``base``'s physics to ``logs``; replay ``checks``; write the servo file and its PNG to ``out``."""
    model = get_servo(base)
    fit = fit_bench(model, logs, fields=fields, max_evals=max_evals, progress=progress)
    check_before = tuple(log_mae_rad(model, log) for log in checks)
    check_after = tuple(log_mae_rad(model, log, measured=fit.physics) for log in checks)
    if out is None:
        return ServoFitResult(fit, check_before, check_after, None, None)
    records = [_record(lg, model, b, a, False) for lg, b, a in zip(logs, fit.log_mae_initial_rad, fit.log_mae_rad)]
    records += [_record(lg, model, b, a, True) for lg, b, a in zip(checks, check_before, check_after)]
    # A servo file's base is a catalog model: a file fitted from another file keeps that file's
    # base and its figures, the fitted ones replaced.
    catalog_base, kept = (model.name, {}) if model.file is None else file_base(model.file)
    figures = {**kept, **fit.figures()}
    path = write_servo_file(out, name or default_name(out), catalog_base, figures,
                            Provenance(command=command, fitted=fit.fields, logs=tuple(records)))
    png = plot_fit(plot_path(path), model, fit, [*logs, *checks], held_out=[False] * len(logs) + [True] * len(checks))
    return ServoFitResult(fit, check_before, check_after, path, png)


def plot_fit(path: str | os.PathLike, base: ServoModel, fit: BenchFit, logs: Sequence[BenchLog],
             *, held_out: Sequence[bool]) -> Path:
    """One panel per log: goal, measured, base figures and fitted figures replayed; PNG, atomically."""
    import io

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(logs), 1, figsize=(10, 2.2 * len(logs) + 0.6), squeeze=False, sharex=False)
    for ax, log, out in zip(axes[:, 0], logs, held_out):
        t = log.goals.t_s
        before = run_bench(base, log.goals, log.pendulum, kp=log.kp, vin_v=log.vin_v, q0_rad=float(log.position_rad[0]))
        after = run_bench(base, log.goals, log.pendulum, kp=log.kp, vin_v=log.vin_v, q0_rad=float(log.position_rad[0]),
                          measured=fit.physics)
        ax.plot(t, log.goals.goal_rad, color="0.6", lw=0.8, ls=":", label="goal")
        ax.plot(t, log.position_rad, color="k", lw=1.2, label="measured")
        ax.plot(t, before, color="tab:orange", lw=0.9, label=f"{base.name} ({1000 * np.mean(np.abs(before - log.position_rad)):.1f} mrad)")
        ax.plot(t, after, color="tab:blue", lw=1.0, label=f"fitted ({1000 * np.mean(np.abs(after - log.position_rad)):.1f} mrad)")
        lo = min(log.position_rad.min(), after.min(), before.min()) - 0.15
        hi = max(log.position_rad.max(), after.max(), before.max()) + 0.15
        ax.set_ylim(lo, hi)
        kp = f"kp {log.kp:g}" if log.kp is not None else "factory kp"
        ax.set_title(f"{Path(log.path).name}: {kp}, {log.pendulum.mass_kg:g} kg at {log.pendulum.length_m:g} m"
                     + ("  (held out)" if out else ""), fontsize=9, loc="left")
        ax.set_ylabel("angle (rad)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7, loc="upper right", ncol=4)
    axes[-1, 0].set_xlabel("time (s)", fontsize=8)
    fig.suptitle(f"{fit.servo}: measured against fitted; fitted {', '.join(fit.fields)}", fontsize=8, wrap=True)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    return write_bytes_atomic(Path(path), buf.getvalue())
