"""The paper's reported numbers (Tables I and II), for side-by-side comparison."""
TABLE_I = {  # average return ± std (Hopper, Walker) and Fetch return
    "gail": {"hopper": (3604.94, 18.85), "walker": (7128.18, 710.64), "fetch": (-7.65, 5.15)},
    "digail": {"hopper": (3632.48, 9.37), "walker": (7262.67, 138.09), "fetch": (-6.13, 4.99)},
    "eairl": {"hopper": (3615.72, 7.54), "walker": (7339.17, 41.24), "fetch": (-3.67, 2.07)},
    "seairl": {"hopper": (3630.86, 5.69), "walker": (7212.81, 49.92), "fetch": (-3.31, 1.78)},
}
TABLE_II = {  # average success rate
    "gail": {"fetch": 0.46, "mt10": 0.14, "ml5": 0.20},
    "digail": {"fetch": 0.73, "mt10": 0.46, "ml5": 0.72},
    "eairl": {"fetch": 0.82, "mt10": 0.43, "ml5": 0.30},
    "seairl": {"fetch": 0.97, "mt10": 0.82, "ml5": 0.98},
}
