"""Sinks fed from a recorded trace: Rerun recordings, FlightGear stream, plots."""
