"""Numbers that follow the scene (beyond the seed; its Fig. 12 keeps "2" on the toy that
stayed while the eraser moved).

On each re-detection: an object that did not move keeps its number; one that moved keeps
its number (matched by its size and colour), so its pattern follows it; a new one gets
the lowest free number; a removed one frees its number.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from camproj.perception.detect import DetectedObject

STAYED_M = 0.03  # reference points this close: the same object, not moved
MOVED_MAX_M = 0.40  # farther than this is never the same object
APPEARANCE_MAX = 0.35  # normalised size + colour distance for a moved object


@dataclass(frozen=True)
class Track:
    number: int
    p_pi_w: np.ndarray
    extent_m: np.ndarray
    colour: np.ndarray  # mean RGB of the region, 0..1


def appearance(o: DetectedObject, rgb: np.ndarray, labels: np.ndarray) -> np.ndarray:
    m = labels == o.label
    return rgb[m].mean(axis=0) / 255.0 if m.any() else np.zeros(3)


def _distance(a: Track, ext: np.ndarray, col: np.ndarray) -> float:
    size = np.abs(np.sort(a.extent_m[:2]) - np.sort(ext[:2])).sum() / max(
        float(np.sort(a.extent_m[:2]).sum()), 1e-3
    )
    return float(size + np.abs(a.colour - col).sum())


class NumberKeeper:
    def __init__(self) -> None:
        self.tracks: list[Track] = []

    def assign(self, objects: list, rgb: np.ndarray, labels: np.ndarray) -> list:
        """Renumber ``objects`` (detections of the new frame) and update the tracks."""
        if not self.tracks:  # first frame: the detector's left-to-right numbers
            self.tracks = [
                Track(o.number, o.p_pi_w, o.extent_m, appearance(o, rgb, labels)) for o in objects
            ]
            return objects
        cols = [appearance(o, rgb, labels) for o in objects]
        numbers: dict[int, int] = {}
        free_tracks = {t.number: t for t in self.tracks}
        # 1. stayed: nearest reference points within STAYED_M, closest pairs first
        pairs = sorted(
            (float(np.linalg.norm(t.p_pi_w - o.p_pi_w)), i, t.number)
            for i, o in enumerate(objects)
            for t in self.tracks
        )
        for dist, i, num in pairs:
            if dist > STAYED_M:
                break
            if i not in numbers and num in free_tracks:
                numbers[i] = num
                del free_tracks[num]
        # 2. moved: the most alike remaining track within reach
        cand = sorted(
            (_distance(t, objects[i].extent_m, cols[i]), i, t.number)
            for i in range(len(objects))
            if i not in numbers
            for t in free_tracks.values()
            if np.linalg.norm(t.p_pi_w - objects[i].p_pi_w) <= MOVED_MAX_M
        )
        for dist, i, num in cand:
            if dist > APPEARANCE_MAX:
                break
            if i not in numbers and num in free_tracks:
                numbers[i] = num
                del free_tracks[num]
        # 3. new: the lowest free numbers, left to right
        used = set(numbers.values())
        for i in range(len(objects)):
            if i not in numbers:
                n = 1
                while n in used:
                    n += 1
                numbers[i] = n
                used.add(n)
        out = [replace(o, number=numbers[i]) for i, o in enumerate(objects)]
        self.tracks = [Track(o.number, o.p_pi_w, o.extent_m, cols[i]) for i, o in enumerate(out)]
        return sorted(out, key=lambda o: o.number)
