"""Physical constants shared by the package: one definition each."""

from __future__ import annotations

G = 9.81
"""Gravitational acceleration g [m/s²]: the cases' gravity, the media's g in the Forchheimer
coefficients (a = 1/k_s = ν/(g K), b g u|u|), the studies' scales (√(gH), ρ g H)."""

__all__ = ["G"]
