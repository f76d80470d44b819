"""Feedback patterns: arrows and numbers on the table, the projector bitmap, the choice."""
