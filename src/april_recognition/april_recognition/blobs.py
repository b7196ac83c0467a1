"""A blob of two objects in a scene's recognition (pure; no rclpy).

A footprint no model fits is taken for two objects pushed together, in one of the ways
two base outlines of the library's explain it (april_recognition.splits). Each way holds
two recognitions (april_recognition.active.ActiveRecognition), one per footprint; every
feature sensed on the blob goes to each way (to the one of its two that explains it),
every goal that missed or could not run too. A way's posterior is its prior
(``exp(-fit / 2)``) times the evidence of its two recognitions (ActiveRecognition.
log_evidence: the same features, split between them); the likeliest way's two are the
blob's objects (april_recognition.scene.SceneObject), and give way to another's when the
evidence turns (a way left without a hypothesis in either is out).
"""

from dataclasses import dataclass

import numpy as np

from april_recognition import active as ac

#: What an object whose footprint no model fits ends with (and its number, from 1).
NO_MODEL_FITS = "no model fits footprint"


@dataclass
class Blob:
    """A footprint no model fits, taken for two objects pushed together (the module's
    docstring).

    Attributes
    ----------
    number : int
        Its footprint's, from 1.
    ways : list of april_recognition.splits.Split
    pairs : list of tuple
        Per way, its two recognitions (april_recognition.active.ActiveRecognition).
    parts : tuple of april_recognition.scene.SceneObject
        The blob's two objects: the likeliest way's recognitions.
    leader : int
        The likeliest way.
    """

    number: int
    ways: list
    pairs: list
    parts: tuple = ()
    leader: int = 0

    def posteriors(self) -> np.ndarray:
        """Each way's probability: its prior fit times its two recognitions' evidence."""
        logs = np.array([-0.5 * w.fit + sum(r.log_evidence for r in pair)
                         for w, pair in zip(self.ways, self.pairs, strict=True)])
        if not np.isfinite(logs).any():
            return np.zeros(len(logs))
        w = np.exp(logs - logs[np.isfinite(logs)].max())
        return w / w.sum()

    def lead(self, way: int) -> None:
        """Make ``way`` the likeliest: its two recognitions its two objects'."""
        self.leader = way
        for part, recognition in zip(self.parts, self.pairs[way], strict=True):
            part.recognition = recognition
            part.footprint = recognition.footprint
            part.finish = None

    def follow(self) -> bool:
        """The likeliest way leads (``posteriors``); with none left, its two objects end:
        no model fits, alone or as two. Whether another way took the lead (its objects'
        hypotheses, the scene's obstacles, changed)."""
        p = self.posteriors()
        if not p.any():
            for part in self.parts:
                if part.finish is None:
                    part.finish = ac.Finish(False, f"{NO_MODEL_FITS} {self.number}, alone "
                                                   "or as two objects pushed together "
                                                   f"({len(self.ways)} ways tried)")
            return False
        best = int(np.argmax(p))
        if best != self.leader and p[best] > p[self.leader]:
            self.lead(best)
            return True
        return False

    def share(self, candidate, missed: bool, unrun: str | None, given: dict, mine: int,
              found, owner) -> None:
        """A goal's end for every recognition of the blob's but the one it was for
        (object ``mine``'s, when it is one of the blob's): the features the scene's
        objects took (``given``: object index -> features), in each other way to the one
        of its two that explains it (``owner(feature, among, default)``: the scene's
        nearest_explaining; else to the one in the place of the object that took it),
        with the find when the goal's own feature, ``found``, is among them
        (Evidence.found_elsewhere); a goal on the blob that ``missed`` its feature, or
        could not run for ``unrun``, to all of them (Evidence.missed_elsewhere,
        Evidence.could_not_run)."""
        taken = [(k, f) for k, part in enumerate(self.parts)
                 for f in given.get(part.index, [])]
        on_blob = any(part.index == mine for part in self.parts)
        for w, pair in enumerate(self.pairs):
            for k, r in enumerate(pair):
                if w == self.leader and self.parts[k].index == mine:
                    continue                       # the goal's own: it has taken it
                told = False
                if on_blob and missed:
                    r.evidence.missed_elsewhere(candidate)
                    told = True
                elif on_blob and unrun is not None:
                    r.evidence.could_not_run(candidate, unrun)
                if w == self.leader:
                    if told:
                        r.given([])
                    continue                       # its features: given already
                ours = [f for part, f in taken
                        if owner(f, list(enumerate(pair)), part) == k]
                if found is not None and any(f is found for f in ours):
                    r.evidence.found_elsewhere(candidate)
                if ours or told:
                    r.given(ours)
