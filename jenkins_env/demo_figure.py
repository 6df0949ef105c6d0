"""The demo's figure: raster, leader vs decoded velocity, and path, leader and follower."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jenkins_env.constants import BIN_S


def plot_demo(traces: dict, config, path: Path, result: dict) -> None:
    """Raster, leader vs decoded velocity, and path, leader and follower, in one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from jenkins_env.envs.plant import cursor_limit_m

    limit = cursor_limit_m()
    labels = list(traces)
    t_offsets = np.cumsum([0.0] + [len(traces[k]["t"]) * BIN_S for k in labels])
    counts = np.concatenate([traces[k]["counts"] for k in labels])
    counts = counts[:, -1] if counts.ndim == 3 else counts
    t = np.concatenate(
        [traces[k]["t"] - BIN_S + t0 for k, t0 in zip(labels, t_offsets, strict=False)]
    )
    fig = plt.figure(figsize=(13, 11), constrained_layout=True)
    grid = fig.add_gridspec(4, max(2, len(labels)), height_ratios=[1.2, 0.8, 0.8, 1.8])
    raster = fig.add_subplot(grid[0, :])
    raster.imshow(
        np.minimum(counts.T, 3),
        aspect="auto",
        cmap="Greys",
        interpolation="nearest",
        extent=(t[0], t[-1] + BIN_S, counts.shape[1], 0),
    )
    raster.set_ylabel("unit")
    raster.set_title(f"synthetic spikes ({result['encoder']}, {counts.shape[1]} units, 20 ms bins)")
    for axis_index, name in enumerate("xy"):
        ax = fig.add_subplot(grid[1 + axis_index, :], sharex=raster)
        for key, style in (
            ("leader_v", {"color": "#1f77b4", "lw": 1.6, "label": "leader = user's hand (FK)"}),
            (
                "intended",
                {"color": "#2ca02c", "lw": 1.0, "ls": "--", "label": "intended (encoder input)"},
            ),
            (
                "decoded",
                {
                    "color": "#d62728",
                    "lw": 0.8,
                    "alpha": 0.8,
                    "label": f"decoded ({result['decoder']})",
                },
            ),
        ):
            ax.plot(t, np.concatenate([traces[k][key][:, axis_index] for k in labels]), **style)
        ax.set_ylabel(f"v{name} (hand m/s)")
        for t0 in t_offsets[1:-1]:
            ax.axvline(t0, color="0.5", lw=0.8)
        if axis_index == 0:
            ax.legend(loc="upper right", ncol=3, fontsize=8)
            ax.set_title(
                f"hand velocity: decoded vs leader R² {result['velocity_r2_vs_leader']:.2f}, "
                f"gain {result['velocity_gain_vs_leader']:.2f}"
            )
        else:
            ax.set_xlabel("time (s)")
    for i, label in enumerate(labels):
        ax = fig.add_subplot(grid[3, i])
        trace = traces[label]
        ax.plot(*trace["path"].T, color="0.6", lw=2.5, ls=":", label="scripted path")
        ax.plot(*trace["leader"].T, color="#1f77b4", lw=1.2, label="leader (hand)")
        ax.plot(*trace["follower"].T, color="#d62728", lw=1.0, label="follower")
        if label == "center-out":
            from jenkins_env.envs.task import CenterOutTask

            for target in CenterOutTask(config).targets:
                ax.add_patch(Circle(target, config.target_window_m, color="#2ca02c", alpha=0.25))
        segment = result["segments"][label]
        ax.set_title(
            f"{label}: R² {segment['velocity_r2_vs_leader']:.2f}, follower-path RMSE "
            f"{100 * segment['follower_path_rmse_m']:.1f} cm, success {segment['successes']}",
            fontsize=9,
        )
        ax.set_aspect("equal")
        ax.set_xlim(-limit, limit)
        ax.set_ylim(-limit, limit)
        ax.set_xlabel("hand x (m)")
        ax.set_ylabel("hand y (m)")
        ax.legend(loc="upper right", fontsize=8)
    env = result["env"]
    fig.suptitle(
        "jenkins demo: hand (leader) -> encoder -> spikes -> decoder -> cursor filter -> IK -> "
        f"follower\n{env['intention']} user, visual delay {env['visual_delay_s']} s; filter decay "
        f"{env['decay']}, smoothing {env['smoothing_s']} s, gain {env['gain']}"
    )
    fig.savefig(path, dpi=90)
    plt.close(fig)
