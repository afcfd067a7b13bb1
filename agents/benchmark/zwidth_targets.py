"""Issue 10's Z-width target line from a run's K_max rows (``zwidth`` prints it; ``zwidth_plots`` pools runs)."""

from __future__ import annotations

import math

from .zwidth_protocol import CONTROLLERS, DEFAULT_B, VISION_ONLY_SOURCES, b_label


def target_summary(kmax_rows: list[dict], k_top: float = math.inf) -> list[str]:
    """Issue 10's Z-width target: the best vision-only row's K_max at the default B against the encoder
    source's (same device setting and hand, best controller of each). One line without passivity
    control, and, where the rows have them, one with the passivity controllers too: they are passive
    by construction at the motors, not at the user port (held frames stop at a few kN/m), and are
    scored by their transparency as well (``transparency.md``). ``k_top``: the grid's largest K; a
    K_max there reads ``>=`` (passive over the whole grid) and the ratio is within the protocol's range."""
    key, out = f"kmax_{b_label(DEFAULT_B)}", []

    def fk(x: float) -> str:
        return f">= {x:,.0f}" if x >= k_top else f"{x:,.0f}"

    for dev, hand in dict.fromkeys((r["device"], r["hand"]) for r in kmax_rows):
        cell = [r for r in kmax_rows if (r["device"], r["hand"]) == (dev, hand)]
        plain = [r for r in cell if not CONTROLLERS[r["controller"]].get("passivity")]
        for label, rows in (("", plain), (" with passivity control", cell if len(plain) < len(cell) else [])):
            enc = [r for r in rows if r["source"] == "encoder"]
            vis = [r for r in rows if r["source"] in VISION_ONLY_SOURCES]
            if not enc or not vis:
                continue
            e, v = max(enc, key=lambda r: r[key]), max(vis, key=lambda r: r[key])
            ratio = v[key] / e[key] if e[key] > 0 else math.nan
            top = " within the grid" if e[key] >= k_top else ""
            out.append(f"- Z-width target{label} ({dev} device, {hand} hand, B = {DEFAULT_B:g} N s/m): best "
                       f"vision-only {v['source']} / {v['controller']} {fk(v[key])} N/m vs encoder / "
                       f"{e['controller']} {fk(e[key])} N/m: {100 * ratio:.0f} %{top} "
                       f"({'met' if ratio >= 0.5 else 'missed'}, target >= 50 %)")
    return out


__all__ = ["target_summary"]
