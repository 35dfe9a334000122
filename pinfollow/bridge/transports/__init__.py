"""The bridge's transports, one :class:`~pinfollow.bridge.transport.Transport` a module.

:func:`pinfollow.bridge.transport.transports` finds every class here that sets its own
``name``: adding a module is enough (CONTRIBUTING.md, "A new transport"). ``udp``
(:mod:`.udp`, the standard library's datagrams) and ``lsl`` (:mod:`.lsl`, Lab Streaming
Layer) are the built-in ones.

Layer: part of the bridge; imports :mod:`pinfollow.bridge` modules below the commands
(the protocol, the transport interface, the ends) and nothing above them.
"""
