"""Motion capture in: marker positions → joint angles on any model, from files and streams.

Modules, one job each: :mod:`.markerset` (the marker set: frame, offset, weight; the
capture volume's placement), :mod:`.kinematics` (markers on a Pinocchio model: positions,
Jacobians), :mod:`.ik` (the per-frame inverse kinematics and its flags), :mod:`.compiled`
(the same steps compiled with numba), :mod:`.calibration` (offsets from a static trial),
:mod:`.trial` (marker positions over time), :mod:`.channels` (which channel holds which
marker), :mod:`.readers` and :mod:`.writers` (C3D, XDF, CSV), :mod:`.xdf` (the XDF
container), :mod:`.live` (a live LSL ``Mocap`` stream), :mod:`.synthetic` (markers placed
on a model, for tests and examples), :mod:`.conversion` (a trial to angles: what
``pinfollow ik`` does), :mod:`.report` (its outputs), :mod:`.isb` (the bundled models'
angles as the ISB reports them). The formats and the method: ``docs/mocap.md``.

Importing this package imports NumPy and Pinocchio only; ezc3d, pyxdf, pylsl and numba
are imported when a file, a stream or the compiled solver needs them.

Layer: an application; imports :mod:`pinfollow.bridge` (its LSL settings) and everything
below it.
"""

from .calibration import StaticReport, calibrate
from .ik import IKFlag, IKFrame, IKResult, IKSettings, MarkerIK
from .live import LslMarkerSource, MarkerSample, open_mocap_outlet
from .markerset import Marker, MarkerSet
from .readers import read_trial
from .trial import MarkerTrial

__all__ = [
    "IKFlag",
    "IKFrame",
    "IKResult",
    "IKSettings",
    "LslMarkerSource",
    "Marker",
    "MarkerIK",
    "MarkerSample",
    "MarkerSet",
    "MarkerTrial",
    "StaticReport",
    "calibrate",
    "open_mocap_outlet",
    "read_trial",
]
