"""workmate."""
