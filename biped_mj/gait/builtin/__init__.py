"""The built-in gait files (JSON; package data)."""
