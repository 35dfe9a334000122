"""Personalisation: fit the participant model to a person's recordings, tune the follower."""
