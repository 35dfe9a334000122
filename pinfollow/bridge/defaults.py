"""Defaults of the bridge's command line (no imports: ``pinfollow --help`` stays fast)."""

#: serve's UDP port.
DEFAULT_PORT = 47800
#: Silence after which serve counts the link as lost and resets the follower [s].
DEFAULT_WATCHDOG = 0.25
#: Prefix of the LSL stream names (``NAME-measurement``, ``NAME-command``).
DEFAULT_LSL_NAME = "pinfollow"
#: The transport of ``--transport`` when none is given.
DEFAULT_TRANSPORT = "udp"
