"""The errors of the vision pipeline."""

from comanip.errors import ComanipError


class VisionError(ComanipError, ValueError):
    """A bad image, frame, camera model or calibration, or a camera that cannot be used."""
