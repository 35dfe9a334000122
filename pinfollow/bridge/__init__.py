"""The bridge to a device: ``pinfollow serve`` (the follower) and ``pinfollow device``.

Modules, one job each: :mod:`.protocol` (the UDP wire format), :mod:`.transport` (the
interface both transports implement), :mod:`.udp` and :mod:`.lsl` (the transports),
:mod:`.config` (a config at the device's rate, the one access to the guarded follower),
:mod:`.serve` (the follower side), :mod:`.device` (the simulated device and person),
:mod:`.log` (streamed trajectory.csv, the run folder's final files), :mod:`.metrics`
(the paper's metrics in bounded memory), :mod:`.timing` (latency histogram, rate,
scheduler). The commands are :mod:`pinfollow.cli.serve` and :mod:`pinfollow.cli.device`;
the wire format: ``docs/bridge.md``.

Layer: an application; imports :mod:`pinfollow.viz` (the live view), :mod:`pinfollow.config`
and everything below them.
"""
