"""The coupling law of ``coupled.Coupled`` (a helper module of a user's follower)."""


def elbow_speed(coupling, shoulder):
    """q̇_elbow [rad/s] for the shoulder's speed [rad/s]."""
    return coupling * shoulder
