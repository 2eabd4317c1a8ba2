"""The reproduction's ablations: one of the paper's two experiments, the same seeds, with some of
its settings changed, each a set of run directories beside the experiments'
(``OUT/ablations/NAME/pK``), counted and tested against the experiment it changes.

An ablation runs for the reproduction's ablation length (``--ablation-generations``, by default
the experiments' own), for the experiments' own length, or for twice it: a question of time asks
for the longer run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

#: ``genotype.initial_junk`` of the dense ablation: 0.55 of the 111 or so codons that are not unit
#: markers junk leaves about 50 links.
DENSE_JUNK = 0.55
#: The acceptance-angle bound of the narrow-eye ablations: a/8 = 7.5 degrees, within the 9.5
#: degrees the wall spans below an eye at the centre at every height.
NARROW_ACCEPT = 60.0
LENGTHS = ("ablation", "experiment", "double")


@dataclasses.dataclass(frozen=True)
class Ablation:
    """One experiment (``"fixed"`` or ``"varying"``) with ``overrides`` (``table.key``: value)
    for ``length`` generations: one of LENGTHS."""

    experiment: str
    overrides: Mapping[str, object]
    length: str = "ablation"
    question: str = ""

    def __post_init__(self) -> None:
        if self.experiment not in ("fixed", "varying"):
            raise ValueError(f"experiment must be 'fixed' or 'varying', got {self.experiment!r}")
        if self.length not in LENGTHS:
            raise ValueError(f"length must be one of {LENGTHS}, got {self.length!r}")

    def generations(self, experiments: int, ablations: int | None) -> int:
        """Its runs' generations, where the experiments run ``experiments`` and the ablations
        ``ablations`` (None: as many as the experiments)."""
        if self.length == "experiment":
            return experiments
        if self.length == "double":
            return 2 * experiments
        return ablations or experiments

    def settings(self) -> dict[str, object]:
        """What results.json keeps of it."""
        return {
            "experiment": self.experiment,
            "overrides": dict(self.overrides),
            "length": self.length,
            "question": self.question,
        }

    @classmethod
    def from_settings(cls, data: Mapping[str, object]) -> Ablation:
        """The ablation results.json describes: its settings, or (as written by reproductions
        whose ablations all changed the fixed-height experiment) its overrides alone."""
        if "overrides" not in data:
            return cls("fixed", dict(data))
        return cls(
            str(data["experiment"]),
            dict(data["overrides"]),
            str(data.get("length", "ablation")),
            str(data.get("question", "")),
        )

    def describe(self) -> str:
        """Its overrides as ``key = value``, or "the defaults"."""
        return ", ".join(f"{k} = {v}" for k, v in self.overrides.items()) or "the defaults"


#: Our open choices that "What mattered" names (docs/concepts/model.md), each undone in the
#: fixed-height experiment; the acceptance angle bounded in either experiment; the
#: varying-height experiment for twice as long.
ABLATIONS: dict[str, Ablation] = {
    "excitatory-gain-1": Ablation(
        "fixed", {"network.excitatory_weight": 1.0}, question="does our gain of 2 matter?"
    ),
    "crossover-rate-1": Ablation(
        "fixed", {"saga.crossover_rate": 1.0}, question="does our crossover rate of 0.5 matter?"
    ),
    "dense-generation-0": Ablation(
        "fixed",
        {"genotype.initial_junk": DENSE_JUNK},
        question="do our sparse generation-0 networks matter?",
    ),
    "narrow-eyes-fixed": Ablation(
        "fixed",
        {"genotype.max_accept_degrees": NARROW_ACCEPT},
        "experiment",
        "with eyes that cannot be too wide to see a low wall, do C2-like controllers appear?",
    ),
    "narrow-eyes-varying": Ablation(
        "varying",
        {"genotype.max_accept_degrees": NARROW_ACCEPT},
        "experiment",
        "with eyes that cannot be too wide to see a low wall, do varying-height controllers "
        "hold at every height?",
    ),
    "varying-longer": Ablation(
        "varying", {}, "double", "is 1 of 8 near-optimal with varying heights a question of time?"
    ),
}


def select(names: list[str] | None) -> dict[str, Ablation]:
    """The ablations ``names`` (all where empty), or ValueError naming the unknown ones."""
    if not names:
        return dict(ABLATIONS)
    unknown = [n for n in names if n not in ABLATIONS]
    if unknown:
        raise ValueError(
            f"unknown ablation {', '.join(unknown)}: expected one of {', '.join(ABLATIONS)}"
        )
    return {n: ABLATIONS[n] for n in names}
