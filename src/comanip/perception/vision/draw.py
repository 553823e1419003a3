"""Drawing detections onto an image (for `comanip vision detect --out`)."""

from __future__ import annotations

from comanip.perception.vision import deps
from comanip.perception.vision.pose import KEYPOINT_INDEX, SKELETON, Image, Person, check_rgb

_LEFT, _RIGHT, _MID = (60, 200, 255), (255, 120, 40), (80, 255, 80)  # RGB


def draw_persons(rgb: Image, persons: list[Person], min_conf: float = 0.5) -> Image:
    """A copy of `rgb` with each person's box, limbs and keypoints (conf >= min_conf)."""
    cv2 = deps.cv2()
    out = check_rgb(rgb).copy()
    thick = max(1, round(max(out.shape[:2]) / 400))
    for n, person in enumerate(persons):
        x0, y0, x1, y1 = (int(round(v)) for v in person.box)
        cv2.rectangle(out, (x0, y0), (x1, y1), _MID, thick)
        cv2.putText(out, f"{n}: {person.score:.2f}", (x0, max(12, y0 - 4)),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.4 * thick, _MID, thick)
        kp = person.keypoints
        for a, b in SKELETON:
            pa, pb = kp[KEYPOINT_INDEX[a]], kp[KEYPOINT_INDEX[b]]
            if pa[2] >= min_conf and pb[2] >= min_conf:
                color = _LEFT if a.startswith("left") else _RIGHT if a.startswith("right") else _MID
                cv2.line(out, (int(pa[0]), int(pa[1])), (int(pb[0]), int(pb[1])), color, thick)
        for name, i in KEYPOINT_INDEX.items():
            if kp[i, 2] >= min_conf:
                color = _LEFT if name.startswith("left") else _RIGHT if name.startswith(
                    "right") else _MID
                radius = 3 * thick if name.endswith("wrist") else 2 * thick
                cv2.circle(out, (int(kp[i, 0]), int(kp[i, 1])), radius, color, -1)
    return out
