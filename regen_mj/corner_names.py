"""The full car's corner names, in the one order every corner-indexed array uses.

Light on purpose (no imports): the model (`regen_mj.full_car`, which re-exports `CORNERS`), the
energy accounts (`regen_mj.energy`) and the logs name the corners from here.
"""

CORNERS = ("fl", "fr", "rl", "rr")
"""Corner order everywhere: front left, front right, rear left, rear right."""
