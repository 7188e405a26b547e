"""Robots: specs, MJCF import, leg mapping, MJX preparation, gains and the stand test."""
