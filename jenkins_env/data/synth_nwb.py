"""A simulated session as an NWB file: :func:`synthesize_session` and the embedded default.

:func:`synthesize_session` simulates a session (:mod:`jenkins_env.data.synth`) and writes it
with :func:`jenkins_env.data.writer.write_session`, with all the trial columns of DANDI
000070; :func:`default_session_path` is the embedded default (1000 trials, 192 units,
seed 0), written once into the cache.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from jenkins_env.data.movements import BEHAVIOUR_HZ, MAZE_KINDS
from jenkins_env.data.session import KIND_COLUMN, MOVEMENT_KINDS
from jenkins_env.data.synth import GENERATOR_VERSION, SynthConfig, Synthetic, simulate
from jenkins_env.data.writer import MM, millimetres, write_session
from jenkins_env.resources import cache_dir

DEFAULT_TRIALS = 1000
DEFAULT_UNITS = 192
DEFAULT_SEED = 0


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


def _synthetic_trials(synthetic: Synthetic, correct_reach: np.ndarray) -> dict:
    """The 000070 trial columns of a simulated session (targets and barriers in mm).

    Outside the centre-out block there is no maze: ``maze_condition`` is 0, the event times
    are NaN, ``target_positions`` holds the targets shown (pursuit) or the hold point or loop
    centre, and ``hit_target_position`` is where the hand ends the trial.
    """
    trials, conditions = synthetic.trials, synthetic.conditions
    c = trials.condition
    n = len(c)
    maze = c >= 0
    kind = np.where(maze, conditions.kind[np.maximum(c, 0)], 0)
    hit_mm = millimetres(np.where(maze[:, None], conditions.target[np.maximum(c, 0)], 0.0))
    hit_mm[~maze] = millimetres(trials.end_position[~maze])
    target_rows, barrier_rows = [], []
    for k in range(n):
        if not maze[k]:
            target_rows.append(millimetres(trials.targets[k]).reshape(-1, 2))
            barrier_rows.append(np.zeros((0, 4)))
            continue
        rows = [hit_mm[k]]
        if kind[k] == 1:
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
        half = conditions.target[c[k]] * MM / 2
        barrier_rows.append(np.tile([half[0], half[1], 8.0, 30.0], (int(kind[k]), 1)))
    n_targets = np.array([len(rows) for rows in target_rows], dtype=np.uint8)
    first_of_condition = np.zeros(n, dtype=np.uint8)
    first_of_condition[np.unique(c, return_index=True)[1]] = 1
    first_of_condition[~maze] = 0
    u8 = np.uint8
    return {
        "start_time": ("Start time of epoch, in seconds", trials.start),
        "stop_time": ("Stop time of epoch, in seconds", trials.stop),
        "discard_trial": ("flag: 1 if the trial should be thrown away", trials.discard),
        "task_success": (
            "indicates whether the monkey was successful on this trial",
            trials.success,
        ),
        "target_presentation_time": ("time of target presentation", trials.target_on),
        "go_cue_time": ("time of go cue", trials.go_cue),
        "move_begins_time": ("movement onset time", trials.move_begins),
        "move_ends_time": ("movement stop time", trials.move_ends),
        "reaction_time": ("reaction time (s)", trials.move_begins - trials.go_cue),
        "target_positions": (
            "x,y position on screen of all targets presented (mm)",
            target_rows,
        ),
        "hit_target_position": ("x,y position on screen of the target hit (mm)", hit_mm),
        "maze_condition": (
            f"condition 1-{len(conditions.kind)}: kind {MAZE_KINDS}, direction, side; "
            "0 outside the centre-out block",
            (c + 1).astype(u8),
        ),
        "maze_num_targets": ("number of targets presented", n_targets),
        "maze_num_barriers": ("number of barriers presented", kind.astype(u8)),
        "trial_type": ("trial type", np.ones(n, dtype=u8)),
        "trial_version": ("trial version", np.where(kind == 0, 2, 0).astype(u8)),
        "correct_reach": (
            "whether this reach looked like the other reaches of its condition",
            (correct_reach | ~maze).astype(u8),
        ),
        "novel_maze": ("novel maze", np.zeros(n, dtype=u8)),
        "proto_trial": ("whether the trial was the prototype of its condition", first_of_condition),
        "barrier_info": ("(x,y,halfwidth,halfheight)", barrier_rows),
        "target_size": ("half width of the targets (mm)", np.full(n, 8, dtype=u8)),
        KIND_COLUMN: (
            f"movement kind: one of {', '.join(MOVEMENT_KINDS)} (jenkins_env.data.movements)",
            np.array([MOVEMENT_KINDS[k] for k in trials.kind], dtype=object),
        ),
    }


def write_nwb(path: Path, synthetic: Synthetic) -> None:
    """Write ``synthetic`` to ``path`` (overwritten) in the 000070 layout."""
    config: SynthConfig = synthetic.config
    rng = np.random.default_rng([config.seed, 1])
    impedance = rng.uniform(2e5, 8e5, config.n_units)
    correct_reach = rng.random(len(synthetic.trials.condition)) > 0.03
    write_session(
        path,
        identifier=f"jenkins-env-synth-v{GENERATOR_VERSION}-seed{config.seed}-{config.n_trials}x{config.n_units}",
        session_description=f"synthetic Jenkins-like maze reaching session (generator v{GENERATOR_VERSION})",
        spike_times=synthetic.spike_times,
        spike_index=synthetic.spike_index,
        unit_area=synthetic.unit_area,
        observed_until_s=synthetic.duration_s,
        trials=_synthetic_trials(synthetic, correct_reach),
        timestamps=synthetic.timestamps,
        positions={"Hand": synthetic.hand, "Cursor": synthetic.cursor, "Eye": synthetic.eye},
        position_descriptions={"Hand": f"hand position in mm sampled at {BEHAVIOUR_HZ:g} Hz"},
        impedance_ohm=impedance,
        filtering="threshold crossings at -4.5 x RMS, 250 Hz high-pass (synthetic)",
        units_description="synthetic threshold-crossing units (jenkins_env.data.synth)",
        experimenter="jenkins_env.data.synth",
        institution="synthetic",
        experiment_description="Simulated after DANDI 000070 (Churchland et al., Jenkins)",
    )
