"""What a recognition says, in words: why a feature is sensed, how it stopped (pure).

The texts of the decisions of april_recognition.active and april_recognition.choice, so
that the Recognize server's feedback and result, the demo's progress lines and the
offline loop's records say the same things the same way.
"""

import numpy as np

import april_spmodel as sp

#: The stops of a recognition, as its Finish message starts.
RECOGNIZED, BUDGET_SPENT, NOTHING_DISCRIMINATES, NO_HYPOTHESIS, NOT_LOCATED, CONTRADICTED = (
    "recognized", "feature budget spent", "no sensable feature discriminates",
    "no hypothesis", "not located", "contradicted")


def target_text(model: str, target) -> str:
    """``plane face_1 of box``: a model's target (april_recognition.sensable.Target)."""
    return f"{sp.KIND_NAMES[target.kind]} {target.label} of {model}"


def feature_text(candidate) -> str:
    """``plane face_1 of box``: a candidate (april_recognition.sensable.Candidate)."""
    return f"{sp.KIND_NAMES[candidate.kind]} {candidate.label} of {candidate.model}"


def informative_reason(hypotheses, probabilities, k: int, gain: float,
                       entropy: float) -> str:
    """Why hypothesis ``k``'s target is the information-driven choice: the information its
    outcome carries against the hypotheses' entropy, and the best one's rivals."""
    others = [f"{hypotheses[i].model} ({probabilities[i]:.2f})"
              for i in range(1, min(len(hypotheses), 4))]
    return (f" (probability {probabilities[k]:.2f}) tells the most about the "
            f"{len(hypotheses)} hypotheses for its cost: {gain:.2f} nats expected of the "
            f"{entropy:.2f} of their uncertainty; the best's rivals "
            f"{', '.join(others) or 'none'}")


def baseline_reason(probability: float, choice: str) -> str:
    return f" (probability {probability:.2f}): the {choice} choice"


def locating_reason(gain: float, precision: str) -> str:
    return (f", the one hypothesis left: it narrows the location most ({gain:.2f} nats); "
            f"now {precision}")


def precision_text(cov, position_precision: float, angle_precision: float,
                   features: bool = False) -> str:
    """A location's standard deviations (from its covariance ``cov`` (6, 6), m and rad)
    against those asked for; ``features``: those of the sensed features alone."""
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return (f"location std{' by the features' if features else ''} "
            f"{1e3 * std[:3].max():.1f} mm, "
            f"{np.degrees(std[3:].max()):.2f} deg (asked {1e3 * position_precision:.1f}"
            f" mm, {np.degrees(angle_precision):.2f} deg)")


def footprint_left_out(distance: float, yaw: float) -> str:
    """A hypothesis that takes the vision's footprint for a gross error, the footprint
    ``distance`` (m) and ``yaw`` (rad) from where the hypothesis puts the object."""
    return (f"; the vision's footprint taken for a gross error: it is {1e3 * distance:.0f}"
            f" mm, {np.degrees(abs(yaw)):.1f} deg from where the sensed features put the "
            "object")


def footprint_doubted(probability: float) -> str:
    """A recognition's end that holds the vision's footprint a gross error with
    ``probability``."""
    return (f"; the vision's footprint disagrees with the sensed features: a gross error "
            f"of the vision, probability {probability:.2f}")


#: What a recognition's end says when the likeliest hypothesis, placed by the vision's
#: footprint, is contradicted by the goals that missed (``contradicted``).
FOOTPRINT_CONTRADICTED = "the vision's footprint disagrees with the goals"


def contradicted(model: str, missed: int, goals: int, tail: float,
                 trusted: bool) -> str:
    """A recognition's end whose likeliest hypothesis, of ``model`` (or that model over its
    places), is contradicted: under it, ``missed`` of the ``goals`` that found or missed
    their feature on its object, or more, would miss with probability ``tail``;
    ``trusted``: it is where the vision's footprint places it (not a gross error)."""
    text = (f"; the goals contradict the likeliest, {model}: {missed} of the {goals} goals "
            f"on its object missed, so many with probability {tail:.1e} under it")
    return text + (f" ({FOOTPRINT_CONTRADICTED}, or the object is none of the models)"
                   if trusted else "")


def named(hypothesis, p: float, precision: str) -> str:
    """The best hypothesis, its probability and its precision."""
    return f"{hypothesis.model}, probability {p:.3f}, {precision}"


def named_over_places(hypotheses, best, p: float, model_p: float, precision: str) -> str:
    """The best hypothesis named with its model's probability over its places."""
    places = sum(h.model == best.model for h in hypotheses)
    return (f"{best.model}, probability {model_p:.3f} over {places} places, the "
            f"likeliest {p:.3f} ({precision})")


def state(hypotheses, probabilities) -> str:
    """The hypotheses left, in words (at least one)."""
    shown = ", ".join(f"{h.model} {p:.2f}" for h, p in
                      zip(hypotheses[:4], probabilities[:4], strict=True))
    return f"{len(hypotheses)} hypotheses left ({shown})"


def no_hypothesis(features: int) -> str:
    return f"{NO_HYPOTHESIS}: no model of the library fits the {features} features sensed"
