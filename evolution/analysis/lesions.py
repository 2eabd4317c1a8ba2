"""Lesions of a controller's senses (the paper's claim that the best controllers do not use
touch): all six tactile sensors silenced together, then each sensor alone, then each
photoreceptor, each scored on the original's trials. A silenced sensor reads 0; its input unit
still takes its incoming links and noise (evolution may have made it an interneuron)."""

from __future__ import annotations

from sagabot.evolution.analysis.variants import Score, Variant, change_interval
from sagabot.evolution.controller.network import N_TACTILE, UNIT_NAMES

#: Each lesion's name (as analysis.json gives it) and the input units it silences.
LESIONS: dict[str, tuple[int, ...]] = {
    "tactile": tuple(range(N_TACTILE)),
    **{name: (unit,) for unit, name in enumerate(UNIT_NAMES[:N_TACTILE])},
    "left_eye": (N_TACTILE,),
    "right_eye": (N_TACTILE + 1,),
}


def lesion_variants(original: Variant) -> list[Variant]:
    """The original's lesioned variants, in the order of LESIONS."""
    variants = []
    for name, units in LESIONS.items():
        silenced = original.silenced.copy()
        silenced[list(units)] = True
        variants.append(Variant(name, original.eyes, original.network, silenced))
    return variants


def lesion_table(original: Score, lesioned: dict[str, Score]) -> dict[str, dict[str, object]]:
    """Per lesion: worst and mean fitness, and the mean change of E with its 95% interval."""
    table = {}
    for name, score in lesioned.items():
        change, low, high = change_interval(original.scores, score.scores)
        table[name] = {**score.to_dict(), "change": change, "change_ci95": [low, high]}
    return table
