"""The sensor re-layout that lambda weights imply (Section 6.3, Eq. 6-7, Table 9)."""

from __future__ import annotations

from dataclasses import dataclass

from theodolite.bearing.weights import PSI_DEG, Weights


@dataclass(frozen=True)
class SensorMove:
    sensor: int  # 0-based: IR(sensor + 1)
    psi_deg: float
    lam: float
    psi_new_deg: float  # Eq. 6: lambda * psi
    alpha_deg: float  # Eq. 7: |psi_new - psi|


def relayout(weights: Weights, sensors) -> list[SensorMove]:
    moves = []
    for i in sensors:
        psi, lam = PSI_DEG[i], weights.lam[i]
        new = lam * psi
        moves.append(SensorMove(i, psi, lam, new, abs(new - psi)))
    return moves


def fmt_deg(value: float) -> str:
    """Up to 3 decimals without trailing zeros: Table 9 prints 30.834, 27.54, 0."""
    text = f"{value:.3f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text
