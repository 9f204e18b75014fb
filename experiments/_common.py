"""What the study summaries share."""
import numpy as np


def pm(xs, fmt=".2f"):
    """``mean ± std`` (ddof 0) of the values that are not None; the value alone for one; ``—`` for none."""
    xs = [x for x in xs if x is not None]
    if not xs:
        return "—"
    return f"{np.mean(xs):{fmt}} ± {np.std(xs):.2f}" if len(xs) > 1 else f"{xs[0]:{fmt}}"
