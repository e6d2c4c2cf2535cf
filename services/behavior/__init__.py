"""Behavior service: the hug state machine and the Eq. 3 response model."""
