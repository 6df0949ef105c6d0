"""Write a session as NWB in the DANDI 000070 layout.

:func:`write_session` is the one writer: every NWB file the project makes (the synthetic
sessions of :mod:`jenkins_env.data.synth_nwb`, the closed-loop episodes of
:mod:`jenkins_env.evaluation.nwb_export`) goes through it.

Layout written (as in the Jenkins files of 000070): ``units`` (spike_times, electrodes,
electrode_group, obs_intervals), the electrodes table (x, y, z, imp, location, filtering,
group, group_name) over two Utah arrays ("1" in PMd, "2" in M1), ``intervals/trials`` with
the caller's columns (the synthetic session writes all the 000070 ones), and
``processing/behavior/Position/{Hand, Cursor, ...}`` SpatialSeries stored in millimetres with
``conversion = 0.001`` (so readers must honour ``conversion``), plus any extra processing
modules on the same clock. Spike times go in as whole arrays through VectorData/VectorIndex,
not per-unit ``add_unit``. Differences from 000070: ``target_positions`` and
``hit_target_position`` are int16 millimetres (000070 stores uint8 screen coordinates) and
``reaction_time`` is in seconds.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone

import numpy as np

SESSION_START = datetime(2009, 9, 16, tzinfo=timezone.utc)
MM = 1000.0
AREAS = ("PMd", "M1")
"""``unit_area`` codes: 0 is array "1" in PMd, 1 is array "2" in M1."""


@dataclass(frozen=True)
class Series:
    """An extra series on the position clock: ``data`` (T, ...) in ``unit``, stored as given.

    A SpatialSeries when ``reference_frame`` is set, else a TimeSeries.
    """

    name: str
    data: np.ndarray
    unit: str
    description: str = "no description"
    reference_frame: str | None = None


def millimetres(metres) -> np.ndarray:
    """Positions in m as int16 mm: the unit of the target trial columns (the Hand's raw unit)."""
    return np.round(np.asarray(metres, dtype=float) * MM).astype(np.int16)


def write_session(
    path,
    *,
    identifier: str,
    session_description: str,
    spike_times: np.ndarray,
    spike_index: np.ndarray,
    unit_area: np.ndarray,
    observed_until_s: float,
    trials: Mapping[str, tuple[str, np.ndarray | list]],
    timestamps: np.ndarray,
    positions: Mapping[str, np.ndarray],
    position_descriptions: Mapping[str, str] | None = None,
    reference_frame: str = "centre of the workspace",
    impedance_ohm: np.ndarray | None = None,
    filtering: str,
    units_description: str,
    session_start_time: datetime = SESSION_START,
    experimenter: str,
    institution: str | None = None,
    experiment_description: str | None = None,
    processing: Mapping[str, tuple[str, Sequence[Series]]] | None = None,
) -> None:
    """Write one session to ``path`` (overwritten) in the 000070 layout.

    Units: ``spike_times`` (s, flat, sorted within each unit) and ``spike_index`` (cumulative
    end of each unit's times); ``unit_area`` (0 PMd, 1 M1, see ``AREAS``) per unit; every unit
    observed over ``[0, observed_until_s]``; ``impedance_ohm`` per unit (NaN when ``None``).
    ``trials``: column name -> (description, one value per trial, or a list of one array per
    trial for a ragged column), in file order; ``start_time`` and ``stop_time`` are required.
    ``positions``: name -> (T, 2) m on ``timestamps`` (s); ``Hand`` is required and comes
    first. ``processing``: module name -> (description, series on the same timestamps).
    """
    from pynwb import NWBHDF5IO, NWBFile

    unit_area = np.asarray(unit_area, dtype=int)
    n_units = len(unit_area)
    _check_session(spike_times, spike_index, n_units, trials, timestamps, positions)
    nwb = NWBFile(
        session_description=session_description,
        identifier=identifier,
        session_start_time=session_start_time,
        file_create_date=[session_start_time],
        experimenter=[experimenter],
        institution=institution,
        experiment_description=experiment_description,
    )
    impedance = np.full(n_units, np.nan) if impedance_ohm is None else impedance_ohm
    groups, region = _add_electrodes(nwb, unit_area, impedance, filtering)
    nwb.units = _units_table(
        spike_times, spike_index, unit_area, observed_until_s, groups, region, units_description
    )
    nwb.trials = _trials_table(trials)
    hand = _add_positions(nwb, timestamps, positions, position_descriptions or {}, reference_frame)
    for name, (description, series) in (processing or {}).items():
        _add_module(nwb, name, description, series, hand)
    with NWBHDF5IO(str(path), mode="w") as io:
        io.write(nwb)


def _check_session(spike_times, spike_index, n_units, trials, timestamps, positions) -> None:
    """One clear ValueError for inputs that would make a broken or misleading file."""
    ends = np.asarray(spike_index)
    if len(ends) != n_units or n_units == 0:
        raise ValueError(
            f"spike_index has {len(ends)} entries for {n_units} units in unit_area; "
            "give one cumulative end index per unit (at least one unit)"
        )
    if np.any(np.diff(ends) < 0) or ends[0] < 0 or ends[-1] != len(spike_times):
        raise ValueError(
            "spike_index must be non-decreasing cumulative ends with the last equal to "
            f"len(spike_times) ({len(spike_times)}), got last {int(ends[-1])}"
        )
    for required in ("start_time", "stop_time"):
        if required not in trials:
            raise ValueError(f"trials has no {required!r} column; columns: {sorted(trials)}")
    n_trials = len(trials["start_time"][1])
    for name, (_, values) in trials.items():
        if len(values) != n_trials:
            raise ValueError(f"trial column {name!r} has {len(values)} rows for {n_trials} trials")
    if "Hand" not in positions or next(iter(positions)) != "Hand":
        raise ValueError(f"positions must start with 'Hand', got {list(positions)}")
    for name, data in positions.items():
        if np.shape(data) != (len(timestamps), 2):
            raise ValueError(
                f"position {name!r} has shape {np.shape(data)}; expected ({len(timestamps)}, 2)"
            )


def _ragged(name: str, description: str, values: np.ndarray, ends: np.ndarray):
    from hdmf.common import VectorData, VectorIndex

    data = VectorData(name=name, description=description, data=values)
    return data, VectorIndex(
        name=f"{name}_index", data=np.asarray(ends, dtype=np.int64), target=data
    )


def _column(name: str, description: str, data):
    from hdmf.common import VectorData

    return VectorData(name=name, description=description, data=data)


def _add_electrodes(nwb, unit_area: np.ndarray, impedance: np.ndarray, filtering: str):
    from hdmf.common import DynamicTableRegion

    groups = {}
    for a, location in enumerate(AREAS):
        device = nwb.create_device(
            name=f"Utah Array({location})", description="96 channel utah array"
        )
        groups[a] = nwb.create_electrode_group(
            name=str(a + 1),
            description=f"array corresponding to device implanted at {location}",
            location=location,
            device=device,
        )
    n_units = len(unit_area)
    channel = np.arange(n_units) % 96
    x_um, y_um = (channel % 10) * 400.0, (channel // 10) * 400.0
    for u in range(n_units):
        group = groups[int(unit_area[u])]
        nwb.add_electrode(
            x=float(x_um[u]),
            y=float(y_um[u]),
            z=0.0,
            imp=float(impedance[u]),
            location=group.location,
            filtering=filtering,
            group=group,
            group_name=group.name,
        )
    region = DynamicTableRegion(
        name="electrodes",
        description="the electrode each unit came from",
        data=np.arange(n_units),
        table=nwb.electrodes,
    )
    return groups, region


def _units_table(
    spike_times, spike_index, unit_area, observed_until_s, groups, region, description
):
    from hdmf.common import VectorIndex
    from pynwb.misc import Units

    n_units = len(unit_area)
    times, times_index = _ragged(
        "spike_times", "the spike times for each unit", spike_times, spike_index
    )
    electrodes_index = VectorIndex(
        name="electrodes_index", data=np.arange(1, n_units + 1), target=region
    )
    observed = np.tile([[0.0, observed_until_s]], (n_units, 1))
    obs, obs_index = _ragged(
        "obs_intervals",
        "the observation intervals for each unit",
        observed,
        np.arange(1, n_units + 1),
    )
    group_column = _column(
        "electrode_group",
        "the electrode group that each spike unit came from",
        [groups[int(a)] for a in unit_area],
    )
    return Units(
        name="units",
        id=np.arange(n_units),
        columns=[times, times_index, obs, obs_index, region, electrodes_index, group_column],
        description=description,
    )


def _trials_table(trials: Mapping[str, tuple[str, np.ndarray | list]]):
    from pynwb.epoch import TimeIntervals

    columns = []
    for name, (description, values) in trials.items():
        if isinstance(values, list):
            columns.extend(
                _ragged(
                    name,
                    description,
                    np.concatenate(values),
                    np.cumsum([len(row) for row in values]),
                )
            )
        else:
            columns.append(_column(name, description, values))
    n = len(trials["start_time"][1])
    return TimeIntervals(
        name="trials", description="experimental trials", id=np.arange(n), columns=columns
    )


def _add_positions(nwb, timestamps, positions, descriptions, reference_frame):
    """``processing/behavior/Position``, in mm; returns the Hand series (the others link to it)."""
    from pynwb.behavior import Position, SpatialSeries

    behavior = nwb.create_processing_module(
        name="behavior", description="contains monkey movement data"
    )
    position = Position(name="Position")
    hand = None
    for name, data in positions.items():
        series = SpatialSeries(
            name=name,
            data=(np.asarray(data) * MM).astype(np.float32),
            timestamps=timestamps if hand is None else hand,
            reference_frame=reference_frame,
            unit="meters",
            conversion=1.0 / MM,
            description=descriptions.get(name, "no description"),
        )
        position.add_spatial_series(series)
        if hand is None:
            hand = series
    behavior.add(position)
    return hand


def _add_module(nwb, name: str, description: str, series: Sequence[Series], hand) -> None:
    from pynwb import TimeSeries
    from pynwb.behavior import SpatialSeries

    module = nwb.create_processing_module(name=name, description=description)
    for s in series:
        common = dict(
            name=s.name, data=s.data, unit=s.unit, timestamps=hand, description=s.description
        )
        if s.reference_frame is None:
            module.add(TimeSeries(**common))
        else:
            module.add(SpatialSeries(reference_frame=s.reference_frame, **common))
