"""``--transport lsl``: Lab Streaming Layer streams (``pylsl``, the extra ``lsl``)."""

from __future__ import annotations

from ..defaults import DEFAULT_LSL_NAME
from ..protocol import Layout
from ..transport import DeviceEnd, Option, Options, ServeEnd, Transport


class LslTransport(Transport):
    """Two LSL streams, ``NAME-measurement`` and ``NAME-command`` (:mod:`pinfollow.bridge.lsl`)."""

    name = "lsl"
    summary = "Lab Streaming Layer streams NAME-measurement and NAME-command"
    options = (
        Option(
            "--lsl-name",
            "NAME",
            f"LSL: streams NAME-measurement and NAME-command (default {DEFAULT_LSL_NAME})",
            default=DEFAULT_LSL_NAME,
        ),
    )

    @classmethod
    def serve_end(cls, options: Options, layout: Layout) -> ServeEnd:
        """A :class:`~pinfollow.bridge.lsl.LslServe` of the streams named ``--lsl-name``."""
        from ..lsl import LslServe

        return LslServe(options.get("lsl_name") or DEFAULT_LSL_NAME, layout)

    @classmethod
    def device_end(cls, options: Options, layout: Layout, rate_hz: float, qdot: bool) -> DeviceEnd:
        """A :class:`~pinfollow.bridge.lsl.LslDevice` publishing ``--lsl-name``-measurement."""
        from ..lsl import LslDevice

        return LslDevice(options.get("lsl_name") or DEFAULT_LSL_NAME, layout, rate_hz, qdot)

    @classmethod
    def listening(cls, end: ServeEnd) -> str:
        """``LSL streams NAME-measurement / NAME-command``."""
        return end.where
