"""Part equivalences for cross-category transfer: a skill learned on one category (teapots)
applied to objects of another (watering cans) whose parts are given as the learned ones.

The map reads ``learned part -> observed part``; on the command line
``body=body,spout=spout,handle=handle``. A learned part the map leaves out (a teapot's lid) has
no counterpart: it is not fitted, and the relations that involve it take no part in the final
pose (:func:`partwarp.skill.transfer.transfer` leaves out relations whose parts are unseen).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from partwarp.observation import Observation


@dataclass(frozen=True)
class PartMap:
    """``pairs``: learned part -> observed part (each observed part used once)."""

    pairs: Mapping[str, str]

    def __post_init__(self) -> None:
        if not self.pairs:
            raise ValueError("a part map needs at least one pair learned=observed")
        observed = list(self.pairs.values())
        twice = sorted({p for p in observed if observed.count(p) > 1})
        if twice:
            raise ValueError(f"the part map gives observed part(s) {', '.join(twice)} to more "
                             "than one learned part")

    @classmethod
    def parse(cls, text: str) -> PartMap:
        """``"body=body,spout=spout"`` (learned=observed, comma-separated)."""
        pairs: dict[str, str] = {}
        for item in filter(None, (s.strip() for s in text.split(","))):
            learned, eq, observed = (s.strip() for s in item.partition("="))
            if not eq or not learned or not observed:
                raise ValueError(f"part map item {item!r} is not learned=observed (e.g. "
                                 "body=body,spout=spout)")
            if learned in pairs:
                raise ValueError(f"the part map names learned part {learned!r} twice")
            pairs[learned] = observed
        return cls(pairs)

    def apply(self, seen: Observation, learned_parts: Iterable[str], *,
              category: str = "object") -> Observation:
        """``seen`` with its clouds under the learned parts' names; ValueError naming a learned
        part the skill does not have, or an observed part ``seen`` lacks."""
        known = list(learned_parts)
        unknown = [p for p in self.pairs if p not in known]
        if unknown:
            raise ValueError(f"the part map names {', '.join(unknown)}, which the skill's "
                             f"category lacks (it has {', '.join(known)})")
        lacking = [f"{o!r} (for {p!r})" for p, o in self.pairs.items() if o not in seen.clouds]
        if lacking:
            raise ValueError(f"the part map names {', '.join(lacking)}, which the observed "
                             f"{category} lacks (it has {', '.join(sorted(seen.clouds))})")
        return Observation({p: seen.clouds[o] for p, o in self.pairs.items()}, seen.viewpoints)
