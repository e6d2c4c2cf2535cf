"""Gesture perception: hold, rub, pat and squeeze from one pressure sensor and one microphone."""
