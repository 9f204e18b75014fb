import os

os.environ.setdefault("RERUN", "off")
os.environ.setdefault("OMP_NUM_THREADS", "1")
