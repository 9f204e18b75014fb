"""The one palette (imports nothing, so every layer may use it): sub-task latents c (Streamlit pages, Rerun recordings, viser viewer) and the
algorithms (the report's figures and the workbench's pages)."""
from __future__ import annotations

# matplotlib's tab10, in order: c = 0 is blue, 1 orange, 2 green, ...
LATENT_RGB: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207))
NO_LATENT_RGB = (120, 120, 120)


def latent_rgb(c: int) -> tuple[int, int, int]:
    return LATENT_RGB[int(c) % len(LATENT_RGB)]


def latent_hex(c: int) -> str:
    r, g, b = latent_rgb(c)
    return f"#{r:02x}{g:02x}{b:02x}"


def latent_label(c: int) -> str:
    return f"c={int(c)}"


# the algorithms: matplotlib's tab10 too (the report's Figs. 3-4 and the workbench's pages)
ALGO_LABEL = {"gail": "GAIL", "digail": "DIGAIL", "eairl": "EAIRL", "seairl": "SEAIRL", "bc": "BC"}
ALGO_COLOR = {"gail": "#1f77b4", "digail": "#ff7f0e", "eairl": "#2ca02c", "seairl": "#d62728", "bc": "#7f7f7f"}
