"""The default layout a person reads at a glance: the twin in 3D with the event log under it,
one plot of joint angles per leg (commanded, present, and on deploy the twin's ghost), and
load / temperature / score where the recording has them."""

from __future__ import annotations

from typing import Sequence

from gaitbot.view import paths


def default_blueprint(joints: Sequence[str], *, load: bool = False, temperature: bool = False,
                      voltage: bool = False, score: bool = False, fit: bool = False):
    """A ``rerun.blueprint.Blueprint`` for a recording of these joints."""
    import rerun.blueprint as rrb

    left = rrb.Vertical(rrb.Spatial3DView(origin=paths.TWIN, name="twin (3D)"),
                        rrb.TextLogView(origin="events", name="poses, faults, stops"), row_shares=[3, 1])
    legs = rrb.Vertical(*[rrb.TimeSeriesView(origin=f"{paths.JOINTS}/{leg}", name=f"leg {leg}: angle (°)")
                          for leg in paths.legs(joints)])
    extra = []
    if load:
        extra.append(rrb.TimeSeriesView(origin=paths.LOAD, name="load (% of max)"))
    if temperature:
        extra.append(rrb.TimeSeriesView(origin=paths.TEMPERATURE, name="temperature (°C)"))
    if voltage:
        extra.append(rrb.TimeSeriesView(origin=paths.VOLTAGE, name="input voltage (V)"))
    if score:
        extra.append(rrb.TimeSeriesView(origin=paths.SCORE, name="best fitness (m)"))
    if fit:
        extra.append(rrb.TimeSeriesView(origin=paths.FIT_ERROR, name="fit error by CMA-ES generation"))
        extra.append(rrb.TextDocumentView(origin=paths.FIT_FACTORS, name="fitted factors"))
    columns = [left, legs] + ([rrb.Vertical(*extra)] if extra else [])
    return rrb.Blueprint(rrb.Horizontal(*columns, column_shares=[3, 2, 2][: len(columns)]),
                         rrb.TimePanel(state="expanded"), collapse_panels=True)
