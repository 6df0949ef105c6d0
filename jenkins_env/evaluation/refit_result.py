"""What a refit run produced: every round's scores and the refit decoder with its card.

:func:`jenkins_env.evaluation.refit.refit` returns a :class:`RefitResult`; ``save`` writes the
decoder as a checkpoint whose card records the rounds, episodes, labels, seeds, what changed
and every round's scores.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from jenkins_env.evaluation.refit import RefitSettings

REFIT_METHOD = (
    "ReFIT (Gilja et al. 2012): decoded velocity rotated toward the goal, speed kept, zero on "
    "the goal"
)
TRUE_METHOD = "the simulated user's intended velocity (info['intended_velocity'], an upper bound)"


@dataclass(frozen=True)
class RoundScore:
    """One round: the suite's scores of the decoder it produced, and the data it was fit on.

    ``collected`` (None for round 0): the closed-loop episodes this round ran to collect data
    (first seed per task, episodes, bins, their success rate); ``speed_ratio``: a plain
    refit's speed relative to the decoder that ran
    (:func:`~jenkins_env.evaluation.refit.fit_keeping_speed`; None when the speed is not
    kept); ``fit_s``: seconds of the fit.
    """

    round: int
    success_rate: float
    itr_bits_per_s: float
    decoded_velocity_r2: float
    collected: dict | None = None
    training_bins: int | None = None
    speed_ratio: float | None = None
    fit_s: float | None = None


@dataclass
class RefitResult:
    """The refit decoder, what produced it and its score after every round (round 0: before)."""

    decoder: object
    base: str
    base_decoder: object
    suite: str
    settings: RefitSettings
    rounds: list[RoundScore] = field(default_factory=list)
    original_data: dict | None = None

    def to_dict(self) -> dict:
        return {
            "decoder": self.base,
            "suite": self.suite,
            **asdict(self.settings),
            "original_data": self.original_data,
            "rounds": [asdict(r) for r in self.rounds],
            "before": _headline(self.rounds[0]),
            "after": _headline(self.rounds[-1]),
        }

    def card(self, command: str | None = None) -> dict:
        """The refit decoder's card: the fit's own, plus what was refit, how, and the scores.

        ``command``: the command that ran the refit (default: the running one).
        """
        from jenkins_env.checkpoint import command_line

        s = self.settings
        base_card = getattr(self.base_decoder, "card", {}) or {}
        closed_loop = sum(r.collected["bins"] for r in self.rounds[1:])
        data = "the closed-loop bins" + (
            " and the original training data" if s.include_original else ""
        )
        card = dict(self.decoder.card)
        card.pop("training_data", None)
        if s.include_original:
            card["training_data"] = self.original_data
        card.update(
            command=command or command_line(),
            seed=s.seed,
            refit={
                "method": REFIT_METHOD if s.labels == "refit" else TRUE_METHOD,
                "labels": s.labels,
                "suite": self.suite,
                "rounds": s.rounds,
                "episodes_per_task": s.episodes,
                "seed": s.seed,
                "seeds": [
                    {"round": r.round, "first_seeds": r.collected["first_seeds"]}
                    for r in self.rounds[1:]
                ],
                "include_original": s.include_original,
                "keep_speed": s.keeps_speed,
                "closed_loop_bins": closed_loop,
                "base_decoder": {
                    "name": self.base,
                    "kind": base_card.get("kind"),
                    "command": base_card.get("command"),
                    "training_data": base_card.get("training_data"),
                },
                "changed": f"weights refit with the base decoder's own settings on {data} of "
                f"{s.rounds} rounds of {s.episodes} episodes per task"
                + (", at the speed of the decoder that ran" if s.keeps_speed else "")
                + "; settings unchanged",
                "scores": [asdict(r) for r in self.rounds],
            },
        )
        return card

    def save(self, directory, command: str | None = None) -> Path:
        """Write the refit decoder as a checkpoint folder (loads with ``--decoder FOLDER``)."""
        from jenkins_env.checkpoint import save_checkpoint

        checkpoint = self.decoder.to_checkpoint()
        checkpoint.card = self.card(command)
        return save_checkpoint(directory, checkpoint)


def _headline(score: RoundScore) -> dict:
    return {
        "success_rate": score.success_rate,
        "itr_bits_per_s": score.itr_bits_per_s,
        "decoded_velocity_r2": score.decoded_velocity_r2,
    }
