"""A claim of a paper beside our number and the verdict: an entry of ``metrics.json``.

Every number or finding of a paper that a scenario can check becomes one
``{"claim", "paper", "ours", "verdict", "why"}``; ``why`` states the criterion, so the
verdict can be checked by a reader from the numbers beside it.
"""

from __future__ import annotations

#: The verdicts: the criterion holds, or it does not.
REPRODUCED, NOT_REPRODUCED = "reproduced", "not reproduced"


def claim(text: str, paper, ours, ok: bool, why: str) -> dict:
    """One entry of ``metrics.json``'s ``claims``.

    Args:
        text: The finding.
        paper: The paper's numbers.
        ours: Our numbers.
        ok: Whether the criterion holds.
        why: The criterion, in words.
    """
    return {"claim": text, "paper": paper, "ours": ours,
            "verdict": REPRODUCED if ok else NOT_REPRODUCED, "why": why}
