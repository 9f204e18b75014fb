"""Sessions on disk: the session writing/reading API (:mod:`seairl.io.sessions`, the one the
workbench reads through), the Rerun recording, and the MuJoCo scene read-out they use."""
