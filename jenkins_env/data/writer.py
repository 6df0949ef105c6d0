"""Write a simulated session as NWB in the DANDI 000070 layout, and the embedded default.

Layout written (as in the Jenkins files of 000070): ``units`` (spike_times, electrodes,
electrode_group, obs_intervals), the electrodes table (x, y, z, imp, location, filtering,
group, group_name) over two Utah arrays ("1" in PMd, "2" in M1), ``intervals/trials`` with
the 000070 columns, and ``processing/behavior/Position/{Hand, Cursor, Eye}`` SpatialSeries
stored in millimetres with ``conversion = 0.001`` (so readers must honour ``conversion``).
Spike times go in as whole arrays through VectorData/VectorIndex, not per-unit ``add_unit``.
Differences from 000070: ``target_positions`` is int16 millimetres (000070 stores uint8
screen coordinates) and ``reaction_time`` is in seconds.
"""

from __future__ import annotations

import os
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from jenkins_env.data.synth import (
    BEHAVIOUR_HZ,
    GENERATOR_VERSION,
    KINDS,
    SynthConfig,
    Synthetic,
    simulate,
)
from jenkins_env.resources import cache_dir

DEFAULT_TRIALS = 1000
DEFAULT_UNITS = 192
DEFAULT_SEED = 0
SESSION_START = datetime(2009, 9, 16, tzinfo=timezone.utc)
MM = 1000.0


def synthesize_session(
    path,
    *,
    n_trials: int = DEFAULT_TRIALS,
    n_units: int = DEFAULT_UNITS,
    seed: int = DEFAULT_SEED,
    progress: bool = False,
) -> Path:
    """Simulate a session (see :mod:`jenkins_env.data.synth`) and write it to ``path`` as NWB."""
    config = SynthConfig(n_trials=n_trials, n_units=n_units, seed=seed)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    from tqdm import tqdm

    # disable=None: the bar shows on a terminal only, so logs stay clean.
    with tqdm(
        desc="behaviour", unit="cell", disable=None if progress else True, leave=False
    ) as bar:
        synthetic = simulate(config, progress=bar)
        bar.set_description("writing NWB")
        write_nwb(path, synthetic)
    return path


def default_session_path(progress: bool = True) -> Path:
    """The embedded default (1000 trials, 192 units, seed 0), written once into ``cache_dir()``."""
    name = f"jenkins_synth_v{GENERATOR_VERSION}_seed{DEFAULT_SEED}_{DEFAULT_TRIALS}x{DEFAULT_UNITS}.nwb"
    path = cache_dir() / name
    if path.is_file():
        return path
    partial = path.with_name(f"{path.stem}.{os.getpid()}.partial.nwb")
    try:
        synthesize_session(
            partial,
            n_trials=DEFAULT_TRIALS,
            n_units=DEFAULT_UNITS,
            seed=DEFAULT_SEED,
            progress=progress,
        )
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
    return path


def _ragged(name: str, description: str, values: np.ndarray, ends: np.ndarray):
    from hdmf.common import VectorData, VectorIndex

    data = VectorData(name=name, description=description, data=values)
    return data, VectorIndex(
        name=f"{name}_index", data=np.asarray(ends, dtype=np.int64), target=data
    )


def _column(name: str, description: str, data):
    from hdmf.common import VectorData

    return VectorData(name=name, description=description, data=data)


def _add_electrodes(nwb, n_units: int, area: np.ndarray, rng: np.random.Generator):
    from hdmf.common import DynamicTableRegion

    device_names = {0: "Utah Array(PMd)", 1: "Utah Array(M1)"}
    groups = {}
    for a, group_name, location in ((0, "1", "PMd"), (1, "2", "M1")):
        device = nwb.create_device(name=device_names[a], description="96 channel utah array")
        groups[a] = nwb.create_electrode_group(
            name=group_name,
            description=f"array corresponding to device implanted at {location}",
            location=location,
            device=device,
        )
    channel = np.arange(n_units) % 96
    x_um, y_um = (channel % 10) * 400.0, (channel // 10) * 400.0
    impedance = rng.uniform(2e5, 8e5, n_units)
    for u in range(n_units):
        nwb.add_electrode(
            x=float(x_um[u]),
            y=float(y_um[u]),
            z=0.0,
            imp=float(impedance[u]),
            location=groups[int(area[u])].location,
            filtering="threshold crossings at -4.5 x RMS, 250 Hz high-pass (synthetic)",
            group=groups[int(area[u])],
            group_name=groups[int(area[u])].name,
        )
    region = DynamicTableRegion(
        name="electrodes",
        description="the electrode each unit came from",
        data=np.arange(n_units),
        table=nwb.electrodes,
    )
    return groups, region


def _units_table(synthetic: Synthetic, groups, region):
    from hdmf.common import VectorIndex
    from pynwb.misc import Units

    n_units = len(synthetic.spike_index)
    spike_times, spike_index = _ragged(
        "spike_times", "the spike times for each unit", synthetic.spike_times, synthetic.spike_index
    )
    electrodes_index = VectorIndex(
        name="electrodes_index", data=np.arange(1, n_units + 1), target=region
    )
    observed = np.tile([[0.0, synthetic.duration_s]], (n_units, 1))
    obs, obs_index = _ragged(
        "obs_intervals",
        "the observation intervals for each unit",
        observed,
        np.arange(1, n_units + 1),
    )
    group_column = _column(
        "electrode_group",
        "the electrode group that each spike unit came from",
        [groups[int(a)] for a in synthetic.unit_area],
    )
    return Units(
        name="units",
        id=np.arange(n_units),
        columns=[spike_times, spike_index, obs, obs_index, region, electrodes_index, group_column],
        description="synthetic threshold-crossing units (jenkins_env.data.synth)",
    )


def _trials_table(synthetic: Synthetic, rng: np.random.Generator):
    from pynwb.epoch import TimeIntervals

    trials, conditions = synthetic.trials, synthetic.conditions
    c = trials.condition
    n = len(c)
    kind = conditions.kind[c]
    hit_mm = np.round(conditions.target[c] * MM).astype(np.int16)
    n_targets = np.where(kind == 1, 3, 1).astype(np.uint8)
    target_rows, barrier_rows = [], []
    for k in range(n):
        rows = [hit_mm[k]]
        if n_targets[k] == 3:
            for turn in (2.0, -2.0):
                angle = conditions.angle[c[k]] + turn * np.pi / 4
                rows.append(
                    np.round(
                        np.linalg.norm(conditions.target[c[k]])
                        * MM
                        * np.array([np.cos(angle), np.sin(angle)])
                    )
                )
        target_rows.append(np.asarray(rows, dtype=np.int16).reshape(-1, 2))
        barriers = {0: 0, 1: 1, 2: 2}[int(kind[k])]
        half = conditions.target[c[k]] * MM / 2
        barrier_rows.append(np.tile([half[0], half[1], 8.0, 30.0], (barriers, 1)))
    target_positions, target_index = _ragged(
        "target_positions",
        "x,y position on screen of all targets presented (mm)",
        np.concatenate(target_rows),
        np.cumsum([len(r) for r in target_rows]),
    )
    barrier_values = (
        np.concatenate(barrier_rows) if sum(map(len, barrier_rows)) else np.zeros((0, 4))
    )
    barrier_info, barrier_index = _ragged(
        "barrier_info",
        "(x,y,halfwidth,halfheight)",
        barrier_values,
        np.cumsum([len(r) for r in barrier_rows]),
    )
    first_of_condition = np.zeros(n, dtype=np.uint8)
    first_of_condition[np.unique(c, return_index=True)[1]] = 1
    u8 = np.uint8
    columns = [
        _column("start_time", "Start time of epoch, in seconds", trials.start),
        _column("stop_time", "Stop time of epoch, in seconds", trials.stop),
        _column("discard_trial", "flag: 1 if the trial should be thrown away", trials.discard),
        _column(
            "task_success",
            "indicates whether the monkey was successful on this trial",
            trials.success,
        ),
        _column("target_presentation_time", "time of target presentation", trials.target_on),
        _column("go_cue_time", "time of go cue", trials.go_cue),
        _column("move_begins_time", "movement onset time", trials.move_begins),
        _column("move_ends_time", "movement stop time", trials.move_ends),
        _column("reaction_time", "reaction time (s)", trials.move_begins - trials.go_cue),
        target_positions,
        target_index,
        _column("hit_target_position", "x,y position on screen of the target hit (mm)", hit_mm),
        _column(
            "maze_condition",
            f"condition 1-{len(conditions.kind)}: kind {KINDS}, direction, side",
            (c + 1).astype(u8),
        ),
        _column("maze_num_targets", "number of targets presented", n_targets),
        _column("maze_num_barriers", "number of barriers presented", kind.astype(u8)),
        _column("trial_type", "trial type", np.ones(n, dtype=u8)),
        _column("trial_version", "trial version", np.where(kind == 0, 2, 0).astype(u8)),
        _column(
            "correct_reach",
            "whether this reach looked like the other reaches of its condition",
            (rng.random(n) > 0.03).astype(u8),
        ),
        _column("novel_maze", "novel maze", np.zeros(n, dtype=u8)),
        _column(
            "proto_trial",
            "whether the trial was the prototype of its condition",
            first_of_condition,
        ),
        barrier_info,
        barrier_index,
        _column("target_size", "half width of the targets (mm)", np.full(n, 8, dtype=u8)),
    ]
    return TimeIntervals(
        name="trials", description="experimental trials", id=np.arange(n), columns=columns
    )


def write_nwb(path: Path, synthetic: Synthetic) -> None:
    """Write ``synthetic`` to ``path`` (overwritten) in the 000070 layout."""
    from pynwb import NWBHDF5IO, NWBFile
    from pynwb.behavior import Position, SpatialSeries

    config: SynthConfig = synthetic.config
    rng = np.random.default_rng([config.seed, 1])
    nwb = NWBFile(
        session_description=f"synthetic Jenkins-like maze reaching session (generator v{GENERATOR_VERSION})",
        identifier=f"jenkins-env-synth-v{GENERATOR_VERSION}-seed{config.seed}-{config.n_trials}x{config.n_units}",
        session_start_time=SESSION_START,
        file_create_date=[SESSION_START],
        experimenter=["jenkins_env.data.synth"],
        institution="synthetic",
        experiment_description="Simulated after DANDI 000070 (Churchland et al., Jenkins)",
    )
    groups, region = _add_electrodes(nwb, config.n_units, synthetic.unit_area, rng)
    nwb.units = _units_table(synthetic, groups, region)
    nwb.trials = _trials_table(synthetic, rng)

    behavior = nwb.create_processing_module(
        name="behavior", description="contains monkey movement data"
    )
    position = Position(name="Position")
    hand = SpatialSeries(
        name="Hand",
        data=(synthetic.hand * MM).astype(np.float32),
        timestamps=synthetic.timestamps,
        reference_frame="centre of the workspace",
        unit="meters",
        conversion=1.0 / MM,
        description=f"hand position in mm sampled at {BEHAVIOUR_HZ:g} Hz",
    )
    position.add_spatial_series(hand)
    for name, data in (("Cursor", synthetic.cursor), ("Eye", synthetic.eye)):
        position.add_spatial_series(
            SpatialSeries(
                name=name,
                data=(data * MM).astype(np.float32),
                timestamps=hand,
                reference_frame="centre of the workspace",
                unit="meters",
                conversion=1.0 / MM,
            )
        )
    behavior.add(position)
    with NWBHDF5IO(str(path), mode="w") as io:
        io.write(nwb)
