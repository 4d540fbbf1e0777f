"""Campaigns built on the flight test: robustness sets, Monte Carlo, gain tuning."""
