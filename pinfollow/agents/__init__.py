"""What every agent shares: the common base, the parameter declarations, the registry.

:mod:`.base` holds :class:`~pinfollow.agents.base.Agent` (the chain an agent acts on, how
it is built from a config) and :class:`~pinfollow.agents.base.AgentContext`;
:mod:`.parameters` the declaration of a config parameter; :mod:`.registry` finds the agent
types by name or import path; :mod:`.human` the simulated participant's model (reaction
delay, motor noise, minimum-jerk reaching). The agents themselves are in
:mod:`pinfollow.followers` and :mod:`pinfollow.leaders`.

Layer: imports :mod:`pinfollow.errors`, :mod:`pinfollow.files` and :mod:`pinfollow.law`.
"""
