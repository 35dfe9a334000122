"""The control stage: what a loop or a device drives around any follower.

:mod:`.controller` is the bare stage (the follower's command passed through);
:mod:`.guard` the safety stage (measurement checks, joint limits, conditioning records),
with its settings and fault bits in :mod:`.settings` and its common tick on each backend
(``compiled``, ``floats``, ``reference``, chosen once) in :mod:`.backends`.

Layer: imports the agents (:mod:`pinfollow.followers`), :mod:`pinfollow.law`,
:mod:`pinfollow.fast` and :mod:`pinfollow.errors`; nothing of YAML, files or batches.
"""
