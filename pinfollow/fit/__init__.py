"""Personalisation: fit the participant model to a person's recordings, tune the follower.

Layer: an application; imports :mod:`pinfollow.batch` (sweeps, the experiment's
recordings) and everything below it.
"""
