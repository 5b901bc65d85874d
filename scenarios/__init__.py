"""Scenario and sweep files of the paper, and the paper suite; package data, no code."""
