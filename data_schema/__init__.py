"""The JSON Schemas of the experiment file and the trial row, installed as package data."""
