"""How config numbers are written out: seven significant digits, readable in YAML yet exact enough for tiny
sensor units and closely spaced knots (fixed decimal places would break both)."""


def tidy(x: float) -> float:
    return float(f"{float(x):.7g}")
